"""Groot XML: the one place trees enter and leave the project as files.

Behavior trees travel as BehaviorTree.CPP XML so that what the synthesizer
designs opens in Groot2 (or Groot 1), loads in BT.CPP and runs in our
executive alike. Reading and writing live in two modules with one shared
set of rules (the node specs of `nodes.py`, the checks of `groot_read`):

- `groot_read`: safe parsing (no DTD, no entities, bounded depth and size), both
  BT.CPP formats, both node forms, one `InputError` with file and line per
  problem, `Node.line` from the source.
- `groot_write`: deterministic, pretty-printed v4 (default) or v3 text with
  a `<TreeNodesModel>` that makes the file self-describing; atomic writes;
  an optional `<!-- bt-synth provenance: ... -->` comment saying where a
  designed tree came from (`read_provenance` gives its fields back).

The round trip is exact for format 4: `read_tree_text(write_tree(t, c), c)
== t`. For format 3 it is exact up to the Parallel thresholds, which the v3
writer always writes out because BT.CPP v3 requires `success_threshold`.

Typical use:

    tree = read_tree_file("mission.xml", library.catalogue)
    write_tree_file("designed.xml", tree, library.catalogue)          # v4
    groot1_text = write_tree(tree, library.catalogue, format=3)       # Groot 1
"""

from bt_synth.groot_read import (
                                 GrootDocument,
                                 catalogue_from_model,
                                 check_tree,
                                 parse_document,
                                 read_document_file,
                                 read_provenance,
                                 read_tree_file,
                                 read_tree_text,
)
from bt_synth.groot_write import provenance_comment, write_nodes_model, write_tree, write_tree_file
from bt_synth.plan import DEFAULT_LIMITS, MAX_DEPTH, TreeLimits, set_default_limits

__all__ = [
    "DEFAULT_LIMITS",
    "MAX_DEPTH",
    "TreeLimits",
    "set_default_limits",
    "GrootDocument",
    "catalogue_from_model",
    "check_tree",
    "parse_document",
    "provenance_comment",
    "read_document_file",
    "read_provenance",
    "read_tree_file",
    "read_tree_text",
    "write_nodes_model",
    "write_tree",
    "write_tree_file",
]
