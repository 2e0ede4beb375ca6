"""Per-agent blackboards with BehaviorTree.CPP's scoping and remapping rules.

Every agent of a batch has its own blackboard, but the engine stores them
"by key": one `Entry` holds the values of a key for all agents in one numpy
array, so a vectorised leaf reads a `{key}` port as an array of shape
(n_agents,) and writes an output port for the agents it ticked in one
assignment.

Scopes follow BT.CPP v4: the main tree has the root scope and every
`SubTree` instance gets its own scope whose parent is the scope it sits in.
A key is looked up the way `Blackboard::getEntry` does it:

- `@key` always means `key` in the root scope;
- a key stored in the scope itself wins;
- a key remapped by the SubTree (`target="{goal}"`) is the parent's `goal`;
- with `_autoremap="true"`, any other key that does not start with `_` is
  the parent's key of the same name;
- otherwise the key is private to the scope.

A SubTree port given a literal (`target="12.5"`) puts that text into the
subtree's own scope; a typed port reading it parses it with its PortSpec.

Reading a key before anything wrote it (for the agents being ticked) is an
`EngineError`, never a silent zero: the engine cannot know what a sensible
default would be.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from bt_synth.engine.status import EngineError
from bt_synth.nodes import PortSpec, PortValueError

DTYPES = {"int": np.dtype(np.int64), "unsigned": np.dtype(np.int64),
          "double": np.dtype(np.float64), "bool": np.dtype(np.bool_),
          "string": np.dtype(object)}


_PORT_TYPE_OF_KIND = {"b": "bool", "i": "int", "u": "int", "f": "double", "O": "string"}


def dtype_for(port_type: str) -> np.dtype:
    return DTYPES[port_type]


def _storage_dtype(dtype: np.dtype) -> np.dtype:
    if dtype.kind == "b":
        return np.dtype(np.bool_)
    if dtype.kind in "iu":
        return np.dtype(np.int64)
    if dtype.kind == "f":
        return np.dtype(np.float64)
    return np.dtype(object)


class Entry:
    """The values of one blackboard key for every agent of the batch."""

    __slots__ = ("key", "n_agents", "values", "valid", "all_valid", "literal", "_literal_cache",
                 "declared")

    def __init__(self, key: str, n_agents: int, dtype: np.dtype | None = None,
                 literal: str | None = None):
        self.key = key
        self.n_agents = n_agents
        self.values: np.ndarray | None = None
        if dtype is not None:
            values = np.zeros(n_agents, dtype=dtype)
            if values.dtype.kind == "O":
                values[:] = ""
            self.values = values
        self.valid = np.zeros(n_agents, dtype=bool)
        self.all_valid = False
        self.literal = literal
        self._literal_cache: dict[str, np.ndarray] = {}
        self.declared: str | None = None  # the port type that declared it, if any
        if literal is not None:
            self.valid[:] = True
            self.all_valid = True

    @property
    def dtype(self) -> np.dtype | None:
        return None if self.values is None else self.values.dtype

    def declare(self, port_type: str) -> None:
        """Give the entry a storage type if it has none yet (first declaring port wins)."""
        if self.declared is None:
            self.declared = port_type
        if self.values is None and self.literal is None:
            dtype = dtype_for(port_type)
            self.values = np.zeros(self.n_agents, dtype=dtype)
            if np.dtype(dtype).kind == "O":
                self.values[:] = ""

    def write(self, values, agents: np.ndarray | None = None) -> None:
        """Store `values` (a scalar or an array of shape (n_agents,)) for `agents` (all if None)."""
        array = np.asarray(values)
        if array.ndim not in (0, 1) or (array.ndim == 1 and array.shape[0] != self.n_agents):
            raise EngineError(f"blackboard key '{self.key}': expected a scalar or an array of shape "
                              f"({self.n_agents},), got shape {array.shape}")
        if self.values is None:
            dtype = _storage_dtype(array.dtype)
            if self.literal is not None:
                # The literal becomes ordinary typed storage on the first write.
                self.values = self._literal_values(self.literal, dtype)
                self.literal = None
            else:
                self.values = np.zeros(self.n_agents, dtype=dtype)
                if np.dtype(dtype).kind == "O":
                    self.values[:] = ""
        try:
            if agents is None:
                self.values[:] = array
                self.valid[:] = True
                self.all_valid = True
            else:
                self.values[agents] = array[agents] if array.ndim == 1 else array
                if not self.all_valid:
                    self.valid |= agents
                    self.all_valid = bool(self.valid.all())
        except (TypeError, ValueError) as exc:
            raise EngineError(f"blackboard key '{self.key}' holds {self.values.dtype} values; "
                              f"cannot store {array.dtype} values: {exc}") from None

    def _literal_values(self, text: str, dtype: np.dtype) -> np.ndarray:
        port_type = _PORT_TYPE_OF_KIND[dtype.kind]
        try:
            value = PortSpec(name=self.key, type=port_type).parse(text)
        except PortValueError as exc:
            raise EngineError(f"blackboard key '{self.key}' holds the text '{text}', "
                              f"which cannot take {port_type} values: {exc}") from None
        return np.full(self.n_agents, value, dtype=dtype)

    def read(self, spec: PortSpec, agents: np.ndarray, reader: str) -> np.ndarray:
        """The values as an array typed for `spec`; every agent in `agents` must have one."""
        if self.literal is not None and self.values is None:
            cached = self._literal_cache.get(spec.type)
            if cached is None:
                try:
                    value = spec.parse(self.literal)
                except PortValueError as exc:
                    raise EngineError(f"{reader}: blackboard key '{self.key}' holds the text "
                                      f"'{self.literal}': {exc}") from None
                cached = np.full(self.n_agents, value, dtype=dtype_for(spec.type))
                cached.flags.writeable = False
                self._literal_cache[spec.type] = cached
            return cached
        if not self.all_valid:
            missing = agents & ~self.valid
            if missing.any():
                who = ", ".join(str(i) for i in np.flatnonzero(missing)[:8])
                raise EngineError(f"{reader}: blackboard key '{self.key}' has no value yet "
                                  f"for agent(s) {who}")
        values = self.values
        if values is None:
            raise EngineError(f"{reader}: blackboard key '{self.key}' has no value yet")
        wanted = dtype_for(spec.type)
        if values.dtype != wanted:
            if values.dtype.kind in "biuf" and wanted.kind in "biuf":
                values = values.astype(wanted)
            else:
                raise EngineError(f"{reader}: blackboard key '{self.key}' holds {values.dtype} "
                                  f"values, the port expects {spec.type}")
        else:
            values = values.view()
        values.flags.writeable = False
        return values


class BlackboardScope:
    """The blackboard of one tree instance (the main tree or one SubTree node)."""

    def __init__(self, name: str, n_agents: int, parent: BlackboardScope | None = None,
                 remap: dict[str, str] | None = None, literals: dict[str, str] | None = None,
                 autoremap: bool = False):
        self.name = name
        self.n_agents = n_agents
        self.parent = parent
        self.root: BlackboardScope = parent.root if parent is not None else self
        self.remap = dict(remap or {})
        self.autoremap = autoremap
        self._storage: dict[str, Entry] = {}
        for key, text in (literals or {}).items():
            self._storage[key] = Entry(self._label(key), n_agents, literal=text)

    def _label(self, key: str) -> str:
        return key if self.parent is None else f"{self.name}:{key}"

    def entry(self, key: str) -> Entry:
        """The entry `key` refers to in this scope, created where BT.CPP would create it."""
        if key.startswith("@"):
            return self.root.entry(key[1:])
        found = self._storage.get(key)
        if found is not None:
            return found
        if self.parent is not None:
            if key in self.remap:
                found = self.parent.entry(self.remap[key])
                self._storage[key] = found
                return found
            if self.autoremap and not key.startswith("_"):
                found = self.parent.entry(key)
                self._storage[key] = found
                return found
        found = Entry(self._label(key), self.n_agents)
        self._storage[key] = found
        return found

    def find(self, key: str) -> Entry | None:
        """The entry `key` refers to, or None if BT.CPP's `getEntry` would find none (no creation)."""
        if key.startswith("@"):
            return self.root.find(key[1:])
        found = self._storage.get(key)
        if found is not None:
            return found
        if self.parent is not None:
            if key in self.remap:
                return self.parent.find(self.remap[key])
            if self.autoremap and not key.startswith("_"):
                return self.parent.find(key)
        return None

    def set(self, key: str, values, agents: np.ndarray | None = None) -> None:
        """Write `values` (scalar or (n_agents,) array) for `agents` (bool mask; all if None)."""
        if agents is not None:
            agents = np.asarray(agents, dtype=bool)
            if agents.shape != (self.n_agents,):
                raise EngineError(f"blackboard key '{key}': agents mask must have shape "
                                  f"({self.n_agents},), got {agents.shape}")
        self.entry(key).write(values, agents)

    def get(self, key: str) -> np.ndarray:
        """A copy of the values of `key` for all agents (EngineError if some agent has none)."""
        entry = self.entry(key)
        if entry.values is None and entry.literal is not None:
            return np.full(self.n_agents, entry.literal, dtype=object)
        if entry.values is None or not entry.all_valid:
            missing = np.flatnonzero(~entry.valid)
            raise EngineError(f"blackboard key '{entry.key}' has no value yet for agent(s) "
                              + ", ".join(str(i) for i in missing[:8]))
        return entry.values.copy()

    def has(self, key: str) -> bool:
        """True if every agent has a value for `key` (does not create the key)."""
        if key.startswith("@"):
            return self.root.has(key[1:])
        found = self._storage.get(key)
        if found is None and self.parent is not None:
            if key in self.remap:
                return self.parent.has(self.remap[key])
            if self.autoremap and not key.startswith("_"):
                return self.parent.has(key)
        return found is not None and found.all_valid

    def keys(self) -> list[str]:
        """Keys stored in or reached from this scope so far."""
        return sorted(self._storage)

    def entries(self) -> Iterable[tuple[str, Entry]]:
        return sorted(self._storage.items())
