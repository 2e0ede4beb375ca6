"""Compiled kernels for the per-tick hot paths of the observations and the leaves.

A rollout of a population ticks a few thousand agents, and most of what a
tick costs in Python is the fixed price of each numpy call (a few
microseconds), paid some hundred times a tick whatever the batch size. The
passes below replace a dozen such calls each with one loop compiled by
numba. They are written so that they give the numpy formulation's results
to the bit: only comparisons, gathers, integer counts, the four basic
operations of IEEE arithmetic and the square root (all correctly rounded
everywhere), in the same order, and `math.hypot`, the C library's function
that numpy's hypot calls too; minima keep a NaN, as numpy's do.
Transcendental functions (cos, sin, arctan2, mod) stay in numpy, whose
vectorised versions may round differently from the C library numba calls:
a kernel takes their values as input. The tests compare each kernel with
its numpy formulation on random input.

`kernel(function)` compiles on first use and caches the machine code on
disk (numba's `cache=True`), so importing a module stays cheap and a new
process (a rollout worker) does not compile again. A first compilation
takes seconds, so each caller keeps its array formulation for the
executive: an observation runs the compiled passes from
`observation.COMPILED_FROM` agents, or at any size when its owner asks
(`Observation.compiled`; a rollout always does, its one-tree windows and
small teams ticking thousands of times), and `leaves.search.COMPILED_FROM`
map cells; the executive's few vehicles never wait for a compiler in the
middle of a mission, and the tests compare the two ways on the same input.
"""

from __future__ import annotations

from collections.abc import Callable

_COMPILED: dict = {}


def kernel(function: Callable) -> Callable:
    """`function` compiled by numba (nopython, cached on disk), made on first use."""
    compiled = _COMPILED.get(function)
    if compiled is None:
        import numba

        compiled = _COMPILED[function] = numba.njit(cache=True)(function)
    return compiled
