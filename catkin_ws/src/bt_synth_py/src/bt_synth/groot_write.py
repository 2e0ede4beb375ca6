"""Writing `BehaviorTree` values as Groot / BehaviorTree.CPP XML.

The writer builds the text itself instead of serialising a DOM: the output
must be byte-for-byte deterministic (same tree, same file, so seeded runs
can be compared with `diff` and trees can be cached by their XML), and a
hand-rolled printer fixes attribute order, indentation and escaping in one
place. The tree is checked against the catalogue first; an invalid tree is
a programming error and raises `ValueError` rather than writing a file that
BT.CPP would refuse.

Format 4 (the default, BT.CPP v4 and Groot2):

    <root BTCPP_format="4" main_tree_to_execute="MainTree">
        <BehaviorTree ID="MainTree">
            <ReactiveFallback>
                <Sequence>
                    <InPursueRange range="30"/>
                    <Pursue speed="2.5"/>
                </Sequence>
                <SubTree ID="Search" area="{search_area}"/>
            </ReactiveFallback>
        </BehaviorTree>
        ...
        <TreeNodesModel>
            <Condition ID="InPursueRange">
                <input_port name="range" type="double" default="30.0">pursue range, m</input_port>
            </Condition>
        </TreeNodesModel>
    </root>

Custom leaves use the compact form (the element name is the node ID). The
`<TreeNodesModel>` lists every custom node of the catalogue, sorted by ID,
each port with its direction, C++ type name, default and description, as
BT.CPP's `writeTreeNodesModelXML` does, so Groot2 shows the palette. What
BT.CPP has no field for (the judgment or execution time, `needs_safety`,
an action's `code` and `reacts`,
port bounds, tunability and the choices of a string port, `;`-separated as
BT.CPP writes string lists) goes into the node's `<MetadataFields>`, the
v4 extension point, so `groot_read` can rebuild the same node specs from
the file alone.

Format 3 (Groot 1, BT.CPP v3): `BTCPP_format="3"`, the explicit form
`<Action ID="..."/>` / `<Condition ID="..."/>` for custom nodes, the v3
spellings `SequenceStar` and `RetryUntilSuccesful`, Parallel
`success_threshold` / `failure_threshold` (always both: BT.CPP v3 has no
default for `success_threshold`, so the v4 defaults are written out), a
`<SubTree>` with plain-key remappings when every remapping is a `{key}`,
else `<SubTreePlus>` with `__autoremap`; model port attributes in the
alphabetical order Groot 1 saves them in.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from pathlib import Path

from bt_synth.atomic import write_text_atomic
from bt_synth.errors import InputError
from bt_synth.groot_read import RESERVED_TAGS, XML_NAME, check_tree
from bt_synth.nodes import (
    BUILTIN_NODES,
    SUBTREE,
    V3_NAMES,
    V3_PORT_NAMES,
    NodeCatalogue,
    NodeSpec,
    PortSpec,
    blackboard_key,
)
from bt_synth.tree import BehaviorTree, Node

FORMATS = (3, 4)
INDENT = "    "

_CXX_TYPE_NAMES = {"string": "std::string", "double": "double", "int": "int",
                   "unsigned": "unsigned int", "bool": "bool"}
_MODEL_TAGS = {"action": "Action", "condition": "Condition", "control": "Control",
               "decorator": "Decorator"}
_XML_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def write_tree(tree: BehaviorTree, catalogue: NodeCatalogue, *, format: int = 4,
               provenance: Mapping[str, object] | None = None) -> str:
    """The XML text of `tree` (and the TreeNodesModel of `catalogue`) in BT.CPP format 4 or 3.

    `provenance` (field -> value, in the order given) becomes one XML comment
    after the declaration (see `provenance_comment`)."""
    if format not in FORMATS:
        raise ValueError(f"format must be 3 or 4, not {format!r}")
    try:
        check_tree(tree, catalogue)
    except InputError as err:
        where = f"line {err.line}: " if err.line is not None else ""
        raise ValueError(f"cannot write an invalid tree: {where}{err.message}") from None
    out = _Printer()
    out.line(0, '<?xml version="1.0" encoding="UTF-8"?>')
    if provenance:
        out.line(0, provenance_comment(provenance))
    out.open(0, "root", [("BTCPP_format", str(format)), ("main_tree_to_execute", tree.main)])
    for tree_id, root in tree.trees:
        out.open(1, "BehaviorTree", [("ID", tree_id)])
        _write_node(out, 2, root, catalogue, format)
        out.close(1, "BehaviorTree")
    _write_model(out, 1, catalogue, format)
    out.close(0, "root")
    return out.text()


def provenance_comment(fields: Mapping[str, object]) -> str:
    """`<!-- bt-synth provenance: key=value ... -->`: where a designed tree came from.

    A comment, because BT.CPP, Groot2 and our reader all skip comments, so the
    file stays a plain tree for every tool. Values are written as given
    (floats with repr, a value with spaces or quotes JSON-quoted), so the same
    fields give the same bytes; no value may hold "--" (which would end an
    XML comment) or a line break.
    """
    parts = []
    for key, value in fields.items():
        text = repr(value) if isinstance(value, float) else str(value)
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key) or "--" in text or "\n" in text:
            raise ValueError(f"provenance field {key}={text!r} cannot go into an XML comment")
        if re.search(r'[\s"]', text):
            text = json.dumps(text)
        parts.append(f"{key}={text}")
    return "<!-- bt-synth provenance: " + " ".join(parts) + " -->"


def write_nodes_model(catalogue: NodeCatalogue, *, format: int = 4) -> str:
    """A document holding only the TreeNodesModel: a node palette Groot can import."""
    if format not in FORMATS:
        raise ValueError(f"format must be 3 or 4, not {format!r}")
    out = _Printer()
    out.line(0, '<?xml version="1.0" encoding="UTF-8"?>')
    out.open(0, "root", [("BTCPP_format", str(format))])
    _write_model(out, 1, catalogue, format)
    out.close(0, "root")
    return out.text()


def write_tree_file(path: str | Path, tree: BehaviorTree, catalogue: NodeCatalogue, *,
                    format: int = 4, provenance: Mapping[str, object] | None = None) -> None:
    """Write `write_tree(...)` to `path` atomically (`bt_synth.atomic`): a reader (the executive,
    Groot) sees either the old file or the new one, never a half-written tree."""
    write_text_atomic(path, write_tree(tree, catalogue, format=format, provenance=provenance))


def _write_node(out: _Printer, depth: int, node: Node, catalogue: NodeCatalogue, fmt: int) -> None:
    spec = catalogue.get(node.id)
    tag, attrs = _element(node, spec, fmt)
    if not node.children:
        out.empty(depth, tag, attrs)
        return
    out.open(depth, tag, attrs)
    for child in node.children:
        _write_node(out, depth + 1, child, catalogue, fmt)
    out.close(depth, tag)


def _element(node: Node, spec: NodeSpec, fmt: int) -> tuple[str, list[tuple[str, str]]]:
    named = [("name", node.name)] if node.name else []
    if spec.category == SUBTREE:
        return _subtree_element(node, named, fmt)
    ports = dict(node.ports)
    if spec.builtin:
        if fmt == 3:
            # BT.CPP v3 reads every built-in port it declares; write the defaults out.
            for port in spec.ports:
                if port.name not in ports and port.default is not None:
                    ports[port.name] = port.default
            renames = V3_PORT_NAMES.get(node.id, {})
            ports = {renames.get(k, k): v for k, v in ports.items()}
            tag = V3_NAMES.get(node.id, node.id)
        else:
            tag = node.id
        return tag, named + sorted(ports.items())
    _check_name(node.id, "node ID")
    if fmt == 4:
        if node.id in RESERVED_TAGS:
            raise ValueError(f"node ID '{node.id}' is a reserved element name and cannot be written")
        return node.id, named + sorted(ports.items())
    return _MODEL_TAGS[spec.category], [("ID", node.id)] + named + sorted(ports.items())


def _subtree_element(node: Node, named: list[tuple[str, str]],
                     fmt: int) -> tuple[str, list[tuple[str, str]]]:
    ports = dict(node.ports)
    autoremap = ports.pop("_autoremap", None)
    remaps = sorted(ports.items())
    if fmt == 4:
        extra = [("_autoremap", autoremap)] if autoremap is not None else []
        return "SubTree", [("ID", node.subtree)] + named + remaps + extra
    # remaps that are all exact `{key}` references are written as plain attributes
    keys = [key for key, (_, value) in zip((blackboard_key(value) for _, value in remaps), remaps)
            if key is not None and value == "{" + key + "}"]
    if autoremap is None and len(keys) == len(remaps):
        return "SubTree", [("ID", node.subtree)] + named + [
            (name, key) for (name, _), key in zip(remaps, keys)]
    extra = [("__autoremap", autoremap)] if autoremap is not None else []
    return "SubTreePlus", [("ID", node.subtree)] + named + remaps + extra


# --------------------------------------------------------------------------- model


def _write_model(out: _Printer, depth: int, catalogue: NodeCatalogue, fmt: int) -> None:
    customs = sorted((s for s in catalogue.custom if s.id not in BUILTIN_NODES), key=lambda s: s.id)
    if not customs:
        out.empty(depth, "TreeNodesModel", [])
        return
    out.open(depth, "TreeNodesModel", [])
    for spec in customs:
        _write_model_entry(out, depth + 1, spec, fmt)
    out.close(depth, "TreeNodesModel")


def _write_model_entry(out: _Printer, depth: int, spec: NodeSpec, fmt: int) -> None:
    _check_name(spec.id, "node ID")
    if spec.id in RESERVED_TAGS:
        raise ValueError(f"node ID '{spec.id}' is a reserved element name and cannot be written")
    tag = _MODEL_TAGS.get(spec.category)
    if tag is None:
        raise ValueError(f"node '{spec.id}' of category '{spec.category}' cannot be a custom node")
    metadata = _metadata(spec)
    description = spec.description.strip()
    if not spec.ports and not description and not metadata:
        out.empty(depth, tag, [("ID", spec.id)])
        return
    out.open(depth, tag, [("ID", spec.id)])
    for port in spec.ports:
        _check_name(port.name, f"port name of '{spec.id}'")
        attrs = [("name", port.name), ("type", _CXX_TYPE_NAMES.get(port.type, "std::string"))]
        if port.default is not None:
            attrs.append(("default", port.default))
        if fmt == 3:
            attrs.sort()
        element = {"input": "input_port", "output": "output_port", "inout": "inout_port"}.get(port.direction)
        if element is None:
            raise ValueError(f"port '{port.name}' of '{spec.id}' has unknown direction '{port.direction}'")
        out.text_element(depth + 1, element, attrs, port.description.strip())
    if description:
        out.text_element(depth + 1, "description", [], description)
    if metadata:
        out.open(depth + 1, "MetadataFields", [])
        for key, value in metadata:
            out.empty(depth + 2, "Metadata", [(key, value)])
        out.close(depth + 1, "MetadataFields")
    out.close(depth, tag)


def _metadata(spec: NodeSpec) -> list[tuple[str, str]]:
    items: list[tuple[str, str]] = []
    if spec.time:
        items.append(("time", repr(float(spec.time))))
    if spec.needs_safety:
        items.append(("needs_safety", "true"))
    if spec.code:
        items.append(("code", str(spec.code)))
    if spec.reacts:
        items.append(("reacts", "true"))
    for port in spec.ports:
        items.extend(_port_metadata(port))
    return items


def _port_metadata(port: PortSpec) -> list[tuple[str, str]]:
    items = []
    if port.minimum is not None:
        items.append((f"{port.name}.minimum", repr(float(port.minimum))))
    if port.maximum is not None:
        items.append((f"{port.name}.maximum", repr(float(port.maximum))))
    if port.tunable:
        items.append((f"{port.name}.tunable", "true"))
    if port.choices:
        if any(";" in choice or not choice for choice in port.choices):
            raise ValueError(f"choices of port '{port.name}' cannot be written: a choice is empty or "
                             "contains ';' (the separator)")
        items.append((f"{port.name}.choices", ";".join(port.choices)))
    return items


# --------------------------------------------------------------------------- printing


def _check_name(name: str, what: str) -> None:
    if not XML_NAME.match(name):
        raise ValueError(f"{what} '{name}' is not an XML name (letters, digits, '_', '-', '.')")


def _check_text(value: str) -> None:
    bad = _XML_INVALID.search(value)
    if bad:
        raise ValueError(f"character U+{ord(bad.group()):04X} cannot appear in XML (in {value!r})")


def _attribute(value: str) -> str:
    _check_text(value)
    return (value.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;").replace("\t", "&#9;").replace("\n", "&#10;").replace("\r", "&#13;"))


def _text(value: str) -> str:
    _check_text(value)
    return value.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace("\r", "&#13;")


class _Printer:
    """Indented lines of XML; attributes in the order given."""

    def __init__(self) -> None:
        self._lines: list[str] = []

    def line(self, depth: int, text: str) -> None:
        self._lines.append(INDENT * depth + text)

    @staticmethod
    def _head(tag: str, attrs: list[tuple[str, str]]) -> str:
        return "<" + tag + "".join(f' {key}="{_attribute(value)}"' for key, value in attrs)

    def open(self, depth: int, tag: str, attrs: list[tuple[str, str]]) -> None:
        self.line(depth, self._head(tag, attrs) + ">")

    def empty(self, depth: int, tag: str, attrs: list[tuple[str, str]]) -> None:
        self.line(depth, self._head(tag, attrs) + "/>")

    def close(self, depth: int, tag: str) -> None:
        self.line(depth, f"</{tag}>")

    def text_element(self, depth: int, tag: str, attrs: list[tuple[str, str]], text: str) -> None:
        if text:
            self.line(depth, self._head(tag, attrs) + ">" + _text(text) + f"</{tag}>")
        else:
            self.empty(depth, tag, attrs)

    def text(self) -> str:
        return "\n".join(self._lines) + "\n"
