"""Sets of agents as Python integers: bit i set means agent i is in the set.

Why integers and not numpy boolean arrays: a control node does the same few
set operations whatever the batch size (which agents to tick, which
succeeded, which must be halted), and on a Python `int` each of them costs
about 50 ns for one agent and a fraction of a microsecond for a thousand,
whereas every numpy call costs about a microsecond even on one element.
That keeps one agent fast (the executive) and a large batch fast (rollouts)
with the same code. Leaves compute with numpy, so the engine converts at the
leaf boundary only; `AgentSets` does those conversions and caches the
boolean array of recently used sets (always the full batch and the sets
pinned by the caller, such as the agents a rollout ticks an instance for),
so that a leaf ticked for a set met before costs one dict lookup instead of
an unpacking. The other way, a read-only boolean array (a condition's
answer kept for the tick and asked again) is turned into its set once.

`CountBuckets` keeps a small per-agent counter (Repeat cycles, Retry
attempts, Parallel successes/failures) as one set per count value, so
incrementing and "count reached k" stay set operations too.
"""

from __future__ import annotations

import numpy as np

from bt_synth.engine.status import FAILURE, RUNNING, SUCCESS

_CACHE_LIMIT = 256
_PIN_LIMIT = 16
# Row k holds status code _SPLIT_CODES[k]: SUCCESS, FAILURE, RUNNING.
_SPLIT_CODES = np.array([[SUCCESS], [FAILURE], [RUNNING]], dtype=np.uint8)


class AgentSets:
    """Conversions between agent sets (ints) and numpy arrays for `n_agents` agents.

    Boolean arrays handed out may be shared (cached) and are then
    read-only; callers must not modify them. The last `_CACHE_LIMIT` sets
    converted are cached (then the cache starts again, keeping the full
    batch, the empty set and the pinned sets).
    """

    def __init__(self, n_agents: int):
        if n_agents < 1:
            raise ValueError(f"a batch needs at least one agent, got n_agents={n_agents}")
        self.n_agents = n_agents
        self.n_bytes = (n_agents + 7) // 8
        self.all = (1 << n_agents) - 1
        # Read-only boolean arrays of recently converted sets (leaves may look up here first).
        self.bool_cache: dict[int, np.ndarray] = {}
        self._pinned: dict[int, np.ndarray] = {}
        self.pin(self.all)
        self.pin(0)
        # id of a read-only array -> (the array, its set); the array is held, so the id stays its own.
        self._frozen_sets: dict[int, tuple[np.ndarray, int]] = {}

    def pin(self, agents: int) -> None:
        """Keep the set's boolean array cached for good (a set the caller ticks again and again).

        At most `_PIN_LIMIT` sets besides the full and the empty one are pinned.
        """
        if agents in self._pinned or len(self._pinned) >= _PIN_LIMIT + 2:
            return
        array = self.bool_cache.get(agents)
        if array is None:
            array = self._frozen(agents)
        self._pinned[agents] = self.bool_cache[agents] = array

    def _unpack(self, agents: int) -> np.ndarray:
        raw = np.frombuffer(agents.to_bytes(self.n_bytes, "little"), dtype=np.uint8)
        return np.unpackbits(raw, count=self.n_agents, bitorder="little").view(bool)

    def _frozen(self, agents: int) -> np.ndarray:
        array = self._unpack(agents)
        array.flags.writeable = False
        return array

    def to_bool(self, agents: int) -> np.ndarray:
        """The set as a boolean array of shape (n_agents,) (possibly shared: read-only)."""
        cached = self.bool_cache.get(agents)
        if cached is not None:
            return cached
        if len(self.bool_cache) >= _CACHE_LIMIT:
            self.bool_cache.clear()
            self.bool_cache.update(self._pinned)
        array = self._frozen(agents)
        self.bool_cache[agents] = array
        return array

    def from_bool(self, array: np.ndarray) -> int:
        """The set of agents where `array` (shape (n_agents,)) is true."""
        if self.n_agents == 1:
            return 1 if array[0] else 0
        flags = array.flags
        if not flags.writeable and flags.owndata:     # frozen, and no view of a buffer that may change
            known = self._frozen_sets.get(id(array))
            if known is not None and known[0] is array:
                return known[1]
            agents = int.from_bytes(np.packbits(array, bitorder="little").tobytes(), "little")
            if len(self._frozen_sets) >= _CACHE_LIMIT:
                self._frozen_sets.clear()
            self._frozen_sets[id(array)] = (array, agents)
            return agents
        return int.from_bytes(np.packbits(array, bitorder="little").tobytes(), "little")

    def indices(self, agents: int) -> np.ndarray:
        """Agent indices in the set, ascending."""
        return np.flatnonzero(self.to_bool(agents))

    def from_indices(self, indices) -> int:
        out = 0
        for i in np.asarray(indices, dtype=np.int64).ravel():
            if not 0 <= i < self.n_agents:
                raise ValueError(f"agent index {i} out of range 0..{self.n_agents - 1}")
            out |= 1 << int(i)
        return out

    def split_statuses(self, statuses: np.ndarray) -> tuple[int, int, int]:
        """(SUCCESS, FAILURE, RUNNING) sets of a uint8 status array of shape (n_agents,)."""
        if self.n_agents == 1:
            code = int(statuses[0])
            return (1 if code == SUCCESS else 0, 1 if code == FAILURE else 0,
                    1 if code == RUNNING else 0)
        nb = self.n_bytes
        raw = np.packbits(statuses == _SPLIT_CODES, axis=1, bitorder="little").tobytes()
        return (int.from_bytes(raw[:nb], "little"), int.from_bytes(raw[nb:2 * nb], "little"),
                int.from_bytes(raw[2 * nb:], "little"))

    def matrix(self, sets: list[int]) -> np.ndarray:
        """A (len(sets), n_agents) boolean matrix, one row per set."""
        if not sets:
            return np.zeros((0, self.n_agents), dtype=bool)
        nb = self.n_bytes
        raw = np.frombuffer(b"".join(s.to_bytes(nb, "little") for s in sets), dtype=np.uint8)
        bits = np.unpackbits(raw.reshape(len(sets), nb), axis=1, bitorder="little")
        return bits[:, :self.n_agents].view(bool)

    def describe(self, agents: int, limit: int = 8) -> str:
        """`agents 0, 3, 7` for error messages."""
        idx = self.indices(agents)
        text = ", ".join(str(i) for i in idx[:limit])
        if len(idx) > limit:
            text += f", ... ({len(idx)} in all)"
        return ("agent " if len(idx) == 1 else "agents ") + text


class CountBuckets:
    """A non-negative counter per agent, stored as {count: set of agents}.

    Agents absent from every bucket have count 0. Only non-empty buckets are
    kept, so for one agent there is at most one bucket and for a batch there
    are at most as many as there are distinct counts.
    """

    __slots__ = ("buckets",)

    def __init__(self) -> None:
        self.buckets: dict[int, int] = {}

    def increment(self, agents: int) -> None:
        if not agents:
            return
        old = self.buckets
        new: dict[int, int] = {}
        moved = 0
        for count, members in old.items():
            rising = members & agents
            staying = members ^ rising
            if staying:
                new[count] = new.get(count, 0) | staying
            if rising:
                new[count + 1] = new.get(count + 1, 0) | rising
                moved |= rising
        zero_rising = agents & ~moved
        if zero_rising:
            new[1] = new.get(1, 0) | zero_rising
        self.buckets = new

    def reset(self, agents: int) -> None:
        if not agents or not self.buckets:
            return
        keep = ~agents
        self.buckets = {c: m & keep for c, m in self.buckets.items() if m & keep}

    def at_least(self, count: int) -> int:
        """Agents whose count is >= `count`; for count <= 0 every agent (-1, all bits set)."""
        if count <= 0:
            return -1
        out = 0
        for c, members in self.buckets.items():
            if c >= count:
                out |= members
        return out

    def exactly(self, count: int) -> int:
        """Agents whose count is `count`; for 0 the complement of all buckets (caller masks)."""
        if count == 0:
            out = 0
            for members in self.buckets.values():
                out |= members
            return ~out
        return self.buckets.get(count, 0)

    def values(self, sets: AgentSets) -> np.ndarray:
        out = np.zeros(sets.n_agents, dtype=np.int64)
        for c, members in self.buckets.items():
            out[sets.to_bool(members)] = c
        return out
