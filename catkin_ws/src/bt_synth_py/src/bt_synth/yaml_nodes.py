"""Small helpers over PyYAML's composed nodes, shared by the located readers.

Libraries and scenarios are validated on `yaml.compose` output rather than
on loaded Python values, because composed nodes keep their source marks:
every error can then name the line it is about. These helpers answer the
questions both readers ask of a node: which line, what kind of value, and
the value under a key.
"""

from __future__ import annotations

import yaml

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
