"""Reading Groot / BehaviorTree.CPP XML into `BehaviorTree` values, safely.

Tree files come from users, from Groot and from other tools, so the reader
treats them as untrusted. It drives expat directly instead of going through
`xml.etree`: a handful of handlers build a small element tree that keeps the
line of every start tag (error messages and `Node.line` need it), and the
parser refuses any document type declaration outright. A behavior tree never
needs a DTD, and without one there are no entity definitions, so entity
expansion ("billion laughs"), external entities and external DTDs cannot
happen; only the five predefined entities and character references remain.
Size is bounded too, so a hostile file can exhaust neither the stack nor
memory nor the time of an executive that must keep ticking: `TreeLimits`
caps the text's bytes (checked before parsing), its elements (counted while
parsing), its nesting, and the nodes and depth of the tree with every
SubTree expanded (a chain of small trees can stand for a huge one; measured
by `bt_synth.plan`, which owns the expansion and the per-node checks). The
defaults are far above any designed or hand-written tree; the CLI's
`--max-tree-*` options and the executive's `~max_tree_*` parameters change
them.

Reading is a pipeline of two steps with explicit inputs:

1. `parse_document(text)` -> `GrootDocument`: well-formed XML with a
   `<root>`, the format (`BTCPP_format`), the `<BehaviorTree>` elements and
   the `<TreeNodesModel>` (already turned into node specs).
2. `GrootDocument.tree(catalogue)` -> `BehaviorTree`: every element resolved
   against a `NodeCatalogue` and checked. Without a catalogue the document's
   own `<TreeNodesModel>` is used, so a file written by `groot_write` is
   self-describing.

Both BT.CPP formats are read, in both the compact (`<InPursueRange/>`) and
the explicit (`<Condition ID="InPursueRange"/>`) form:

- `BTCPP_format="4"`: checked as BT.CPP v4 would load it. BT.CPP v3 names
  (`SequenceStar`, `RetryUntilSuccesful`, `SubTreePlus`, Parallel
  `success_threshold`) are errors with a hint at the v4 spelling.
- `BTCPP_format="3"`, or no `BTCPP_format` at all (Groot 1 and BT.CPP v3
  never write one; v4 writers always do): v3 spellings are mapped through
  `nodes.V3_ALIASES` / `V3_PORT_ALIASES`; v4 spellings are accepted too.
  In a v3 `<SubTree>` a remapping names a key without braces
  (`target="goal"` means `{goal}`) and `__shared_blackboard="true"` is read
  as `_autoremap="true"`; `<SubTreePlus>` takes `{key}` or literal values
  and `__autoremap`.

Every problem is one `InputError` naming the file, the line and the node:
malformed XML, a DTD or entity, unknown node types, wrong child counts,
unknown, missing or badly typed ports, a SubTree naming a missing tree,
recursive SubTrees, a missing main tree. The first problem found is
reported: the document's structure and its TreeNodesModel are checked
first, then the nodes in document order, then the SubTree references.
`_uid` and `_fullpath` attributes, which BT.CPP adds when it exports a
running tree, are run metadata and are ignored; scripted
pre/post-conditions (`_skipIf`, `_onSuccess`, ...) and the code of Script,
ScriptCondition and Precondition must parse as BT.CPP's scripting language.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn
from xml.parsers import expat

from bt_synth.errors import InputError
from bt_synth.nodes import (
    ACTION,
    BUILTIN_NODES,
    CONDITION,
    CONTROL,
    DECORATOR,
    SUBTREE,
    V3_ALIASES,
    V3_PORT_ALIASES,
    NodeCatalogue,
    NodeSpec,
    PortSpec,
    PortValueError,
    blackboard_key,
)
from bt_synth.plan import (
    DEFAULT_LIMITS,
    MAX_DEPTH,
    SCRIPT_ATTRIBUTES,
    TreeLimits,
    article,
    check_expanded_extent,
    check_node_fields,
    check_references,
    check_script,
    default_limits,
    describe,
)
from bt_synth.tree import BehaviorTree, Node

# Element names with a fixed meaning; custom node IDs may not take them.
EXPLICIT_TAGS: dict[str, str] = {"Action": ACTION, "Condition": CONDITION,
                                 "Control": CONTROL, "Decorator": DECORATOR}
RESERVED_TAGS = frozenset({"root", "BehaviorTree", "TreeNodesModel", "include", "SubTree",
                           "SubTreePlus", "input_port", "output_port", "inout_port",
                           "description", "MetadataFields", "Metadata", *EXPLICIT_TAGS})
XML_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")

# Attributes BT.CPP writes when it exports a live tree: run metadata, not tree content.
RUN_METADATA_ATTRIBUTES = frozenset({"_uid", "_fullpath"})

PORT_DIRECTIONS = {"input_port": "input", "output_port": "output", "inout_port": "inout"}

# C++ type names (as BT.CPP demangles them) onto the port types of nodes.py.
_CXX_TYPES: dict[str, str] = {
    "std::string": "string", "string": "string", "BT::AnyTypeAllowed": "string",
    "double": "double", "float": "double", "long double": "double",
    "bool": "bool",
    "int": "int", "long": "int", "long int": "int", "long long": "int", "short": "int",
    "int8_t": "int", "int16_t": "int", "int32_t": "int", "int64_t": "int",
    "unsigned": "unsigned", "unsigned int": "unsigned", "unsigned long": "unsigned",
    "unsigned long long": "unsigned", "unsigned short": "unsigned", "unsigned char": "unsigned",
    "size_t": "unsigned", "std::size_t": "unsigned",
    "uint8_t": "unsigned", "uint16_t": "unsigned", "uint32_t": "unsigned", "uint64_t": "unsigned",
}


def port_type_from_cxx(type_name: str | None) -> str:
    """The nodes.py port type for a TreeNodesModel `type` attribute.

    Numbers and bools map onto int / unsigned / double / bool and are
    checked; every other C++ type (std::string, a message type, no type at
    all) is carried as an opaque string that any value satisfies.
    """
    if type_name is None:
        return "string"
    name = type_name.strip()
    for prefix in ("std::", ""):
        if name.startswith(prefix) and name[len(prefix):] in _CXX_TYPES:
            return _CXX_TYPES[name[len(prefix):]]
    return _CXX_TYPES.get(name, "string")


# --------------------------------------------------------------------------- XML


@dataclass
class Element:
    """One XML element as the reader sees it: tag, attributes, line, children, text."""

    tag: str
    attrs: dict[str, str]
    line: int
    children: list[Element] = field(default_factory=list)
    text_parts: list[str] = field(default_factory=list)

    @property
    def text(self) -> str:
        return "".join(self.text_parts)


class _Refused(Exception):
    def __init__(self, message: str, line: int):
        super().__init__(message)
        self.message = message
        self.line = line


def parse_xml(source: str | bytes, *, path: str, limits: TreeLimits | None = None) -> Element:
    """Parse XML text into `Element`s, refusing DTDs, entities and text beyond `limits`.

    `bytes` are decoded as their XML declaration says (UTF-8 by default);
    `str` is taken as already decoded.
    """
    limits = limits or default_limits()
    if isinstance(source, str):
        parser = expat.ParserCreate(encoding="utf-8")
        try:
            data = source.encode("utf-8")
        except UnicodeEncodeError as err:
            bad_line = source.count("\n", 0, err.start) + 1
            raise InputError("the text holds a character that is not valid Unicode (a lone surrogate)",
                             path, bad_line) from None
    else:
        parser = expat.ParserCreate()
        data = source
    if len(data) > limits.max_bytes:
        raise InputError(f"the tree is {len(data):,} bytes of XML, more than the limit of {limits.max_bytes:,} "
                         "bytes (see TreeLimits: --max-tree-bytes, ~max_tree_bytes)", path)
    parser.buffer_text = True
    elements = 0
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list[Element] = []
    top: list[Element] = []

    def line() -> int:
        return parser.CurrentLineNumber

    def refuse_doctype(name: str, *_: object) -> NoReturn:
        raise _Refused("document type declarations (<!DOCTYPE ...>) are not accepted in tree files; "
                       "remove it (a behavior tree needs no DTD, and entities could be abused)", line())

    def refuse_entity(name: str, *_: object) -> NoReturn:
        raise _Refused(f"entity declarations are not accepted (entity '{name}')", line())

    def refuse_external(*_: object) -> NoReturn:
        raise _Refused("external entities are not accepted", line())

    def start(tag: str, attrs: dict[str, str]) -> None:
        nonlocal elements
        if len(stack) >= limits.max_depth:
            raise _Refused(f"elements nested deeper than {limits.max_depth} levels", line())
        elements += 1
        if elements > limits.max_nodes:
            raise _Refused(f"more than {limits.max_nodes:,} elements, the limit of a tree file (see TreeLimits: "
                           "--max-tree-nodes, ~max_tree_nodes)", line())
        element = Element(tag=tag, attrs=dict(attrs), line=line())
        if stack:
            stack[-1].children.append(element)
        else:
            top.append(element)
        stack.append(element)

    def end(tag: str) -> None:
        stack.pop()

    def text(data: str) -> None:
        if stack:
            stack[-1].text_parts.append(data)

    parser.StartDoctypeDeclHandler = refuse_doctype
    parser.EntityDeclHandler = refuse_entity
    parser.UnparsedEntityDeclHandler = refuse_entity
    parser.ExternalEntityRefHandler = refuse_external
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = text
    try:
        parser.Parse(data, True)
    except _Refused as refused:
        raise InputError(refused.message, path, refused.line) from None
    except expat.ExpatError as err:
        reason = expat.ErrorString(err.code)
        raise InputError(f"malformed XML: {reason} (column {err.offset + 1})", path, err.lineno) from None
    except LookupError as err:          # an encoding Python does not know
        raise InputError(f"malformed XML: {err}", path, parser.CurrentLineNumber) from None
    except UnicodeError as err:         # bytes the declared encoding cannot decode
        reason = err.reason if isinstance(err, (UnicodeDecodeError, UnicodeEncodeError)) else str(err)
        raise InputError(f"malformed XML: the text does not decode as declared ({reason})", path,
                         parser.CurrentLineNumber) from None
    return top[0]


# --------------------------------------------------------------------------- document


@dataclass
class GrootDocument:
    """A parsed tree file, not yet resolved against a node catalogue.

    - `format`: 4 or 3 (3 also when the file has no `BTCPP_format`).
    - `main`: the main tree's ID.
    - `model`: the custom node specs of the `<TreeNodesModel>`, or None if
      the file has none.
    """

    path: str
    format: int
    main: str
    tree_elements: list[tuple[str, Element]]
    model: list[NodeSpec] | None
    limits: TreeLimits = DEFAULT_LIMITS

    @property
    def has_model(self) -> bool:
        return self.model is not None

    def catalogue_from_model(self) -> NodeCatalogue:
        """The built-in nodes plus the custom nodes this file's TreeNodesModel declares."""
        return NodeCatalogue(self.model or ())

    def tree(self, catalogue: NodeCatalogue | None = None, *, origin: str = "the library") -> BehaviorTree:
        """Resolve and check every node; `catalogue` None means the file's own model.

        `origin` says in error messages where the given catalogue came from.
        """
        if catalogue is None and self.model is not None:
            catalogue = self.catalogue_from_model()
            origin = "the file's <TreeNodesModel>"
        elif catalogue is None:
            catalogue = NodeCatalogue()
            origin = "the built-in nodes (the file has no <TreeNodesModel>; give a library)"
        for tid, element in self.tree_elements:
            if tid in catalogue:
                raise InputError(f"BehaviorTree ID '{tid}' is also the ID of a node type; BT.CPP refuses "
                                 "that, rename the tree", self.path, element.line)
        builder = _TreeBuilder(catalogue=catalogue, origin=origin, path=self.path, format=self.format,
                               tree_ids=[tid for tid, _ in self.tree_elements],
                               model_ids={s.id for s in self.model or ()})
        trees = tuple((tid, builder.node(element.children[0]))
                      for tid, element in self.tree_elements)
        tree = BehaviorTree(main=self.main, trees=trees)
        check_references(tree, path=self.path)
        check_expanded_extent(tree, self.limits, path=self.path)
        return tree


def _parse_root(source: str | bytes, path: str, limits: TreeLimits) -> tuple[Element, int]:
    root = parse_xml(source, path=path, limits=limits)
    if root.tag != "root":
        raise InputError(f"the document element must be <root>, found <{root.tag}>", path, root.line)
    _refuse_text(root, path)
    format_text = root.attrs.get("BTCPP_format")
    if format_text is None:
        return root, 3
    if format_text.strip() in ("3", "4"):
        return root, int(format_text)
    raise InputError(f"BTCPP_format must be \"3\" or \"4\", found \"{format_text}\"", path, root.line)


_PROVENANCE = re.compile(r"<!-- bt-synth provenance: (.*?) -->")
_PROVENANCE_FIELD = re.compile(r'([A-Za-z_][A-Za-z0-9_]*)=("(?:[^"\\]|\\.)*"|\S+)')


def read_provenance(source: str | bytes) -> dict[str, str]:
    """The fields of the `bt-synth provenance` comment a designed tree carries ({} if none).

    Values come back as the text written (quoted ones unquoted); the comment
    itself is ignored by the tree reader, BT.CPP and Groot2 alike.
    """
    text = source.decode("utf-8", "replace") if isinstance(source, bytes) else source
    found = _PROVENANCE.search(text)
    if found is None:
        return {}
    return {key: json.loads(value) if value.startswith('"') else value
            for key, value in _PROVENANCE_FIELD.findall(found.group(1))}


def parse_document(source: str | bytes, *, path: str = "<string>", limits: TreeLimits | None = None) -> GrootDocument:
    """Parse a tree file's text: XML, `<root>`, trees, main tree and TreeNodesModel."""
    limits = limits or default_limits()
    root, fmt = _parse_root(source, path, limits)

    trees: list[tuple[str, Element]] = []
    model_element: Element | None = None
    for child in root.children:
        if child.tag == "BehaviorTree":
            tree_id = child.attrs.get("ID")
            if tree_id is None or not tree_id.strip():
                raise InputError("<BehaviorTree> needs an ID attribute", path, child.line)
            if any(tid == tree_id for tid, _ in trees):
                raise InputError(f"BehaviorTree ID '{tree_id}' is defined twice", path, child.line)
            _refuse_text(child, path)
            if len(child.children) != 1:
                found = "none" if not child.children else str(len(child.children))
                raise InputError(f"<BehaviorTree ID=\"{tree_id}\"> must have exactly 1 child node, "
                                 f"found {found}", path, child.line)
            trees.append((tree_id, child))
        elif child.tag == "TreeNodesModel":
            if model_element is not None:
                raise InputError("only one <TreeNodesModel> is allowed", path, child.line)
            model_element = child
        elif child.tag == "include":
            raise InputError("<include> is not supported: put every BehaviorTree of the mission in "
                             "one file", path, child.line)
        else:
            raise InputError(f"unexpected <{child.tag}> under <root> "
                             "(expected <BehaviorTree> or <TreeNodesModel>)", path, child.line)
    if not trees:
        raise InputError("the document has no <BehaviorTree>", path, root.line)

    main = root.attrs.get("main_tree_to_execute")
    tree_ids = [tid for tid, _ in trees]
    if main is None:
        if len(trees) > 1:
            raise InputError("missing main tree: the document has several BehaviorTrees ("
                             + ", ".join(tree_ids) + ") and no main_tree_to_execute", path, root.line)
        main = tree_ids[0]
    elif main not in tree_ids:
        raise InputError(f"main_tree_to_execute=\"{main}\" names no BehaviorTree of the document "
                         f"(defined: {', '.join(tree_ids)})", path, root.line)

    model = _read_model(model_element, path) if model_element is not None else None
    return GrootDocument(path=path, format=fmt, main=main, tree_elements=trees, model=model, limits=limits)


def read_tree_text(text: str | bytes, catalogue: NodeCatalogue | None = None, *,
                   path: str = "<string>", limits: TreeLimits | None = None) -> BehaviorTree:
    """Read a tree from XML text; `catalogue` None means the text's own TreeNodesModel."""
    return parse_document(text, path=path, limits=limits).tree(catalogue)


def read_tree_file(path: str | Path, catalogue: NodeCatalogue | None = None, *,
                   limits: TreeLimits | None = None) -> BehaviorTree:
    """Read a tree file; `catalogue` None means the file's own TreeNodesModel."""
    return read_document_file(path, limits=limits).tree(catalogue)


def read_document_file(path: str | Path, *, limits: TreeLimits | None = None) -> GrootDocument:
    """`parse_document` on a file's bytes (its XML declaration chooses the encoding)."""
    name = str(path)
    limits = limits or default_limits()
    try:
        size = Path(path).stat().st_size
        if size > limits.max_bytes:
            raise InputError(f"the tree file is {size:,} bytes, more than the limit of {limits.max_bytes:,} bytes "
                             "(see TreeLimits: --max-tree-bytes, ~max_tree_bytes)", name)
        data = Path(path).read_bytes()
    except IsADirectoryError:
        raise InputError("is a directory, not a tree file", name) from None
    except FileNotFoundError:
        raise InputError("no such file", name) from None
    except OSError as err:
        raise InputError(f"cannot read the file: {err.strerror or err}", name) from None
    return parse_document(data, path=name, limits=limits)


def catalogue_from_model(source: GrootDocument | str | bytes, *, path: str = "<string>") -> NodeCatalogue:
    """The built-ins plus the custom nodes declared by a document's TreeNodesModel.

    `source` is a parsed document or XML text; the text may be a tree file
    or a node palette that holds only a `<TreeNodesModel>`.
    """
    if isinstance(source, GrootDocument):
        return source.catalogue_from_model()
    root, _ = _parse_root(source, path, default_limits())
    models = [child for child in root.children if child.tag == "TreeNodesModel"]
    if not models:
        raise InputError("the document has no <TreeNodesModel>", path, root.line)
    if len(models) > 1:
        raise InputError("only one <TreeNodesModel> is allowed", path, models[1].line)
    return NodeCatalogue(_read_model(models[0], path))


# --------------------------------------------------------------------------- TreeNodesModel


def _read_model(model: Element, path: str) -> list[NodeSpec]:
    specs: list[NodeSpec] = []
    seen: set[str] = set()
    model_tags = {**EXPLICIT_TAGS, "SubTree": SUBTREE}
    for entry in model.children:
        category = model_tags.get(entry.tag)
        if category is None:
            raise InputError(f"unexpected <{entry.tag}> in <TreeNodesModel> (expected Action, "
                             "Condition, Control, Decorator or SubTree)", path, entry.line)
        node_id = entry.attrs.get("ID")
        if node_id is None or not node_id.strip():
            raise InputError(f"<{entry.tag}> in <TreeNodesModel> needs an ID attribute", path, entry.line)
        if category == SUBTREE or node_id in BUILTIN_NODES or node_id in V3_ALIASES:
            # A SubTree entry describes a BehaviorTree's interface for the editor, and built-ins
            # are known without a model: neither adds a node type.
            continue
        if node_id in seen:
            raise InputError(f"node '{node_id}' is declared twice in <TreeNodesModel>", path, entry.line)
        if not XML_NAME.match(node_id) or node_id in RESERVED_TAGS:
            raise InputError(f"'{node_id}' cannot be a node ID (it must be an XML name and not one "
                             "of the reserved element names)", path, entry.line)
        seen.add(node_id)
        specs.append(_read_model_entry(entry, node_id, category, path))
    return specs


def _read_model_entry(entry: Element, node_id: str, category: str, path: str) -> NodeSpec:
    ports: list[PortSpec] = []
    description = ""
    metadata: list[tuple[str, str, int]] = []
    for child in entry.children:
        if child.tag in PORT_DIRECTIONS:
            name = child.attrs.get("name")
            if name is None or not XML_NAME.match(name):
                raise InputError(f"<{child.tag}> of '{node_id}' needs a name attribute that is an "
                                 "XML name", path, child.line)
            if name in ("ID", "name") or name.startswith("_"):
                raise InputError(f"'{name}' cannot be a port name of '{node_id}' (ID, name and names "
                                 "starting with '_' are reserved)", path, child.line)
            if any(p.name == name for p in ports):
                raise InputError(f"port '{name}' of '{node_id}' is declared twice", path, child.line)
            port = PortSpec(name=name, type=port_type_from_cxx(child.attrs.get("type")),
                            default=child.attrs.get("default"), description=child.text.strip(),
                            direction=PORT_DIRECTIONS[child.tag])
            if port.default is not None:
                try:
                    port.check(port.default)
                except PortValueError as err:
                    raise InputError(f"default of port '{name}' of '{node_id}': {err}", path,
                                     child.line) from None
            ports.append(port)
        elif child.tag == "description":
            description = child.text.strip()
        elif child.tag == "MetadataFields":
            for item in child.children:
                if item.tag != "Metadata":
                    raise InputError(f"unexpected <{item.tag}> in <MetadataFields> of '{node_id}'",
                                     path, item.line)
                metadata.extend((key, value, item.line) for key, value in item.attrs.items())
        else:
            raise InputError(f"unexpected <{child.tag}> in the model of '{node_id}' (expected "
                             "input_port, output_port, inout_port, description or MetadataFields)",
                             path, child.line)

    time, needs_safety, code, reacts = 0.0, False, 0, False
    by_name = {p.name: p for p in ports}
    for key, value, line in metadata:
        where = f"metadata {key}=\"{value}\" of '{node_id}'"
        if key == "time":
            time = _metadata_number(value, where, path, line)
            if time < 0:
                raise InputError(f"{where}: a time cannot be negative", path, line)
        elif key == "needs_safety":
            needs_safety = _metadata_bool(value, where, path, line)
        elif key == "code":
            if not value.isdigit() or not 1 <= int(value) <= 32767:
                raise InputError(f"{where}: an action code is an integer in [1, 32767]", path, line)
            code = int(value)
        elif key == "reacts":
            reacts = _metadata_bool(value, where, path, line)
        elif "." in key:
            port_name, _, attribute = key.rpartition(".")
            if attribute not in ("minimum", "maximum", "tunable", "choices"):
                continue  # metadata of other tools: informational, not ours to judge
            if port_name not in by_name:
                raise InputError(f"{where}: '{node_id}' has no port '{port_name}'", path, line)
            port = by_name[port_name]
            if attribute == "tunable":
                port = _replace(port, tunable=_metadata_bool(value, where, path, line))
            elif attribute == "choices":
                choices = tuple(value.split(";"))
                if port.type != "string" or not all(choices):
                    raise InputError(f"{where}: choices are ';'-separated non-empty values of a string "
                                     "port", path, line)
                port = _replace(port, choices=choices)
            else:
                port = _replace(port, **{attribute: _metadata_number(value, where, path, line)})
            by_name[port_name] = port
    ports = [by_name[p.name] for p in ports]
    for port in ports:
        if port.minimum is not None and port.maximum is not None and port.minimum > port.maximum:
            raise InputError(f"port '{port.name}' of '{node_id}': minimum {port.minimum:g} is above "
                             f"maximum {port.maximum:g}", path, entry.line)
        if port.default is not None and (port.minimum is not None or port.maximum is not None
                                         or port.choices):
            try:
                port.check(port.default)
            except PortValueError as err:
                raise InputError(f"default of port '{port.name}' of '{node_id}': {err}", path,
                                 entry.line) from None

    children = {CONTROL: (1, None), DECORATOR: (1, 1)}.get(category, (0, 0))
    return NodeSpec(id=node_id, category=category, ports=tuple(ports), min_children=children[0],
                    max_children=children[1], description=description, time=time,
                    needs_safety=needs_safety, code=code, reacts=reacts, line=entry.line)


def _replace(port: PortSpec, **changes: object) -> PortSpec:
    values = {f: getattr(port, f) for f in PortSpec.__dataclass_fields__}
    values.update(changes)
    return PortSpec(**values)


def _metadata_number(value: str, where: str, path: str, line: int) -> float:
    try:
        number = float(value)
    except ValueError:
        raise InputError(f"{where}: expected a number", path, line) from None
    if not math.isfinite(number):
        raise InputError(f"{where}: expected a finite number", path, line)
    return number


def _metadata_bool(value: str, where: str, path: str, line: int) -> bool:
    low = value.strip().lower()
    if low in ("true", "1"):
        return True
    if low in ("false", "0"):
        return False
    raise InputError(f"{where}: expected true or false", path, line)


# --------------------------------------------------------------------------- nodes


def _refuse_text(element: Element, path: str) -> None:
    text = element.text.strip()
    if text:
        shown = text if len(text) <= 30 else text[:27] + "..."
        raise InputError(f"unexpected text \"{shown}\" inside <{element.tag}>", path, element.line)


@dataclass
class _TreeBuilder:
    catalogue: NodeCatalogue
    origin: str
    path: str
    format: int
    tree_ids: list[str]
    model_ids: set[str]

    def error(self, message: str, line: int | None) -> InputError:
        return InputError(message, self.path, line)

    def node(self, element: Element) -> Node:
        _refuse_text(element, self.path)
        if element.tag in ("SubTree", "SubTreePlus"):
            return self.subtree(element)
        attrs = dict(element.attrs)
        declared = EXPLICIT_TAGS.get(element.tag)
        if declared is not None:
            node_id = attrs.pop("ID", None)
            if node_id is None or not node_id.strip():
                raise self.error(f"<{element.tag}> needs an ID attribute naming the node type",
                                 element.line)
        else:
            node_id = element.tag
        node_id = self.resolve_id(node_id, element.line)
        spec = self.catalogue.get(node_id)
        if spec.category == SUBTREE:
            raise self.error(f"write a subtree reference as <SubTree ID=\"...\"/>, not "
                             f"<{element.tag} ID=\"{node_id}\">", element.line)
        if declared is not None and declared != spec.category:
            raise self.error(f"<{element.tag} ID=\"{node_id}\">: {node_id} is {article(spec.category)} "
                             f"{spec.category}, not {article(declared)} {declared}", element.line)
        name = attrs.pop("name", "")
        ports = self.ports(node_id, name, attrs, element.line)
        check_node_fields(spec, name=name, ports=ports, child_count=len(element.children),
                          path=self.path, line=element.line)
        children = tuple(self.node(child) for child in element.children)
        return Node(id=node_id, name=name, ports=tuple(sorted(ports.items())), children=children,
                    line=element.line)

    def resolve_id(self, node_id: str, line: int) -> str:
        if node_id in V3_ALIASES:
            if self.format == 4:
                raise self.error(f"'{node_id}' is the BT.CPP v3 name; with BTCPP_format=\"4\" write "
                                 f"'{V3_ALIASES[node_id]}'", line)
            node_id = V3_ALIASES[node_id]
        if node_id in self.catalogue:
            return node_id
        message = f"unknown node type '{node_id}': not in {self.origin}"
        if node_id in self.tree_ids:
            message += f"; to use the BehaviorTree '{node_id}' write <SubTree ID=\"{node_id}\"/>"
        elif node_id in self.model_ids:
            message += " (the file's <TreeNodesModel> declares it, but the library does not)"
        else:
            close = difflib.get_close_matches(node_id, self.catalogue.ids, n=3, cutoff=0.75)
            if close:
                message += "; did you mean " + " or ".join(f"'{c}'" for c in close) + "?"
        raise self.error(message, line)

    def ports(self, node_id: str, name: str, attrs: dict[str, str], line: int) -> dict[str, str]:
        ports: dict[str, str] = {}
        renames = V3_PORT_ALIASES.get(node_id, {})
        for key, value in attrs.items():
            if key in RUN_METADATA_ATTRIBUTES:
                continue
            if key in SCRIPT_ATTRIBUTES:
                check_script(value, f"{describe(node_id, name)}: {key}", self.path, line)
            if key in renames:
                if self.format == 4:
                    raise self.error(f"{describe(node_id, name)}: '{key}' is the BT.CPP v3 port name; "
                                     f"with BTCPP_format=\"4\" write '{renames[key]}'", line)
                key = renames[key]
            if key in ports:
                raise self.error(f"{describe(node_id, name)}: port '{key}' is given twice", line)
            ports[key] = value
        return ports

    def subtree(self, element: Element) -> Node:
        attrs = dict(element.attrs)
        tag = element.tag
        tree_id = attrs.pop("ID", None)
        if tree_id is None or not tree_id.strip():
            raise self.error(f"<{tag}> needs an ID attribute naming a BehaviorTree", element.line)
        name = attrs.pop("name", "")
        who = f"{describe('SubTree', name)} of '{tree_id}'"
        ports: dict[str, str] = {}
        if self.format == 4:
            if tag == "SubTreePlus":
                raise self.error("'SubTreePlus' is the BT.CPP v3 name; with BTCPP_format=\"4\" write "
                                 "<SubTree> (it takes {key} remappings, literals and _autoremap)",
                                 element.line)
            for legacy in ("__shared_blackboard", "__autoremap"):
                if legacy in attrs:
                    raise self.error(f"{who}: '{legacy}' is BT.CPP v3; with BTCPP_format=\"4\" write "
                                     "_autoremap=\"true\"", element.line)
        elif tag == "SubTree":
            shared = attrs.pop("__shared_blackboard", None)
            if shared is not None:
                ports["_autoremap"] = shared
            for key, value in attrs.items():
                if key in RUN_METADATA_ATTRIBUTES or key.startswith("_"):
                    continue
                if blackboard_key(value) is None:
                    if not value.strip():
                        raise self.error(f"{who}: remapping of '{key}' names no blackboard key",
                                         element.line)
                    attrs[key] = "{" + value.strip() + "}"
        else:
            autoremap = attrs.pop("__autoremap", None)
            if autoremap is not None:
                ports["_autoremap"] = autoremap
        for key, value in attrs.items():
            if key in RUN_METADATA_ATTRIBUTES:
                continue
            if key in SCRIPT_ATTRIBUTES:
                check_script(value, f"{who}: {key}", self.path, element.line)
            if key in ports:
                raise self.error(f"{who}: port '{key}' is given twice", element.line)
            ports[key] = value
        spec = self.catalogue.get("SubTree")
        check_node_fields(spec, name=name, ports=ports, child_count=len(element.children),
                          path=self.path, line=element.line, subtree=tree_id)
        return Node(id="SubTree", name=name, ports=tuple(sorted(ports.items())), subtree=tree_id,
                    line=element.line)


# --------------------------------------------------------------------------- checks


def check_tree(tree: BehaviorTree, catalogue: NodeCatalogue, *, path: str | None = None) -> None:
    """Check a tree value (built in code or read) against a catalogue; raises InputError."""

    def visit(node: Node, depth: int) -> None:
        if depth > MAX_DEPTH - 2:
            raise InputError(f"the tree is nested deeper than {MAX_DEPTH - 2} levels, more than a tree file "
                             "may hold", path, node.line)
        if node.id in V3_ALIASES:
            raise InputError(f"node type '{node.id}' is a BT.CPP v3 name; use '{V3_ALIASES[node.id]}'",
                             path, node.line)
        if node.id not in catalogue:
            raise InputError(f"unknown node type '{node.id}'", path, node.line)
        spec = catalogue.get(node.id)
        if node.id == "SubTree" and not node.subtree:
            raise InputError("a SubTree node needs the ID of the BehaviorTree it refers to", path, node.line)
        if node.id != "SubTree" and node.subtree:
            raise InputError(f"{describe(node.id, node.name)} is not a SubTree but names the tree "
                             f"'{node.subtree}'", path, node.line)
        check_node_fields(spec, name=node.name, ports=dict(node.ports), child_count=len(node.children),
                          path=path, line=node.line, subtree=node.subtree)
        for child in node.children:
            visit(child, depth + 1)

    for tid, _ in tree.trees:
        if tid in catalogue:
            raise InputError(f"BehaviorTree ID '{tid}' is also the ID of a node type; BT.CPP refuses that, "
                             "rename the tree", path, None)
    for _, root in tree.trees:
        visit(root, 1)
    check_references(tree, path=path)
