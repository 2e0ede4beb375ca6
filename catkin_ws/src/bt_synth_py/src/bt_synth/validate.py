"""`bt-synth validate`: decide what a file is, then check it with its own reader.

There is no separate validator: a file is valid exactly when the module that
will use it reads it without error, so validation can never disagree with
use. This module only decides which reader applies and which node catalogue
a tree is checked against:

- `.xml` is a tree. Its nodes are checked against the library given with
  `--library`; else against the file's own `<TreeNodesModel>` (what our
  writer always emits); else against the shipped default library.
- `.yaml` / `.yml` is a library when it has top-level `conditions` or
  `actions`, a scenario when it has top-level `teams`. Libraries are read by
  `bt_synth.library.load_library`, scenarios by the mission-model module
  `bt_synth.scenario.load_scenario`.

Every problem is an `InputError` naming the file (and line where known); the
CLI prints it and exits 1.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path

import yaml

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.groot_read import read_document_file
from bt_synth.yaml_nodes import compose_limited

TREE_SUFFIXES = (".xml",)
YAML_SUFFIXES = (".yaml", ".yml")
LIBRARY_KEYS = ("conditions", "actions")
SCENARIO_KEYS = ("teams",)
SCENARIO_MODULE = "bt_synth.scenario"   # the mission model; provides load_scenario(path)


def validate_path(path: Path, library_path: str | None) -> str:
    """Validate one file; return what it is ('tree', 'library' or 'scenario')."""
    path = Path(path)
    name = str(path)
    if not path.exists():
        raise InputError("no such file", name)
    if not path.is_file():
        raise InputError("not a regular file", name)
    suffix = path.suffix.lower()
    if suffix in TREE_SUFFIXES:
        validate_tree(path, library_path)
        return "tree"
    if suffix in YAML_SUFFIXES:
        kind = yaml_kind(path)
        if kind == "library":
            _load_library(path)
        else:
            _load_scenario(path)
        return kind
    raise InputError(f"cannot tell what '{path.suffix or path.name}' files are: trees are .xml, "
                     "libraries and scenarios .yaml or .yml", name)


def validate_tree(path: Path, library_path: str | None) -> None:
    """Read the tree with the catalogue chosen as the module docstring says."""
    document = read_document_file(path)
    if library_path is not None:
        library = Path(library_path)
        if not library.is_file():
            raise InputError("no such library file", str(library))
        document.tree(_load_library(library).catalogue, origin=f"the library {library}")
    elif document.has_model:
        document.tree(None)
    else:
        document.tree(_load_library(paths.DEFAULT_LIBRARY).catalogue,
                      origin=f"the default library {paths.DEFAULT_LIBRARY.name} (the file has no "
                             "<TreeNodesModel> and no --library was given)")


def yaml_kind(path: Path) -> str:
    """'library' or 'scenario', from the top-level keys of a YAML file."""
    name = str(path)
    try:
        text = path.read_bytes().decode("utf-8")
        root = compose_limited(text, name)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line = mark.line + 1 if mark is not None else None
        raise InputError(f"malformed YAML: {err.problem or err.context}", name, line) from None
    except yaml.YAMLError as err:
        raise InputError(f"malformed YAML: {err}", name) from None
    except UnicodeDecodeError:
        raise InputError("the file is not UTF-8 text", name) from None
    except OSError as err:
        raise InputError(f"cannot read the file: {err.strerror or err}", name) from None
    if not isinstance(root, yaml.MappingNode):
        raise InputError("expected a mapping at the top level (a library with conditions/actions or a "
                         "scenario with teams)", name, 1)
    keys = {str(key.value) for key, _ in root.value if isinstance(key, yaml.ScalarNode)}
    is_library = any(k in keys for k in LIBRARY_KEYS)
    is_scenario = any(k in keys for k in SCENARIO_KEYS)
    if is_library and is_scenario:
        raise InputError("the file has both library keys (conditions/actions) and scenario keys (teams); "
                         "a file is one or the other", name, 1)
    if is_library:
        return "library"
    if is_scenario:
        return "scenario"
    raise InputError("neither a library (top-level conditions/actions) nor a scenario (top-level teams); "
                     "top-level keys: " + (", ".join(sorted(keys)) or "none"), name, 1)


def _load_library(path: Path):
    from bt_synth.library import load_library

    return load_library(path)


def _load_scenario(path: Path) -> None:
    if importlib.util.find_spec(SCENARIO_MODULE) is None:
        raise InputError("this is a scenario file (top-level teams), but this installation has no mission "
                         f"model (module {SCENARIO_MODULE}) to validate scenarios with", str(path))
    importlib.import_module(SCENARIO_MODULE).load_scenario(path)
