"""Small helpers over PyYAML's composed nodes, shared by the located readers.

Libraries and scenarios are validated on `yaml.compose` output rather than
on loaded Python values, because composed nodes keep their source marks:
every error can then name the line it is about. These helpers answer the
questions both readers ask of a node: which line, what kind of value, and
the value under a key, and composing within limits.

PyYAML's composer (and every reader walking its nodes) recurses once per
nesting level, and an alias stands for a whole subtree, so a small hostile
file can exhaust the stack (`RecursionError`) or, read as a tree, memory.
`compose_limited` therefore first walks the parser's event stream, which
is iterative, and refuses a file that is too large, nested too deeply, or
stands for too many nodes once aliases are expanded, with the line where
the limit was crossed; only then does it compose.
"""

from __future__ import annotations

import yaml

from bt_synth.errors import InputError

# Far above any library or scenario (their deepest value is 5 levels down), far below the stack.
MAX_YAML_CHARACTERS = 16 * 2**20
MAX_YAML_DEPTH = 64
MAX_YAML_NODES = 1_000_000   # scalars and collections, each alias counted as the nodes it stands for

_SCALAR_KINDS = {
    "tag:yaml.org,2002:str": "a string",
    "tag:yaml.org,2002:int": "an integer",
    "tag:yaml.org,2002:float": "a number",
    "tag:yaml.org,2002:bool": "true/false",
    "tag:yaml.org,2002:null": "nothing",
}


def line_of(node: yaml.Node) -> int:
    """The 1-based source line a node starts on."""
    return node.start_mark.line + 1


def kind_of(node: yaml.Node) -> str:
    """What a node holds, as an error message says it ("a list", "a number")."""
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    return _SCALAR_KINDS.get(node.tag, f"a value tagged {node.tag}")


def mapping_value(node: yaml.Node, key: str) -> yaml.Node | None:
    """The value node under `key` of a mapping node (None if absent or not a mapping)."""
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            if isinstance(key_node, yaml.ScalarNode) and key_node.value == key:
                return value_node
    return None


def compose_limited(text: str, name: str | None = None) -> yaml.Node | None:
    """`yaml.compose(text)` with the limits above; a limit crossed raises InputError(name, line).

    libyaml's parser (PyYAML's C loader) does the work where PyYAML has it, a
    hundred times faster than the pure-Python one; a file it refuses is read
    again by the pure-Python loader, so that YAML syntax errors propagate as
    the same MarkedYAMLError (same message, same mark) wherever PyYAML runs.
    """
    if len(text) > MAX_YAML_CHARACTERS:
        raise InputError(f"the file is larger than {MAX_YAML_CHARACTERS >> 20} MiB", name)
    fast = getattr(yaml, "CSafeLoader", None)
    if fast is not None:
        try:
            _check_events(text, name, fast)
            return yaml.compose(text, Loader=fast)
        except yaml.YAMLError:
            pass
    _check_events(text, name, yaml.SafeLoader)
    return yaml.compose(text, Loader=yaml.SafeLoader)


def _check_events(text: str, name: str | None, loader) -> None:
    """Walk the event stream (iterative) and refuse excess nesting or alias expansion."""
    sizes: dict[str, int] = {}        # anchor -> nodes its subtree holds
    stack: list[list] = []            # open collections: [anchor, nodes so far]
    total = 0
    for event in yaml.parse(text, Loader=loader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            if len(stack) >= MAX_YAML_DEPTH:
                raise InputError(f"nesting deeper than {MAX_YAML_DEPTH} levels", name,
                                 event.start_mark.line + 1)
            stack.append([event.anchor, 1])
            added = 1
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            anchor, count = stack.pop()
            if anchor is not None:
                sizes[anchor] = count
            if stack:
                stack[-1][1] += count
            continue
        elif isinstance(event, yaml.ScalarEvent):
            added = 1
            if event.anchor is not None:
                sizes[event.anchor] = 1
            if stack:
                stack[-1][1] += 1
        elif isinstance(event, yaml.AliasEvent):
            added = sizes.get(event.anchor, 1)
            if stack:
                stack[-1][1] += added
        else:
            continue
        total += added
        if total > MAX_YAML_NODES:
            raise InputError(f"the file stands for more than {MAX_YAML_NODES:,} values once its aliases are "
                             "expanded", name, event.start_mark.line + 1)
