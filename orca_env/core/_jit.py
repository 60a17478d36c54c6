"""The three ways the core compiles a function with numba, each option set once with its reason.

Every other option keeps numba's default; in particular no ``fastmath``, which would let the
compiler reorder float arithmetic and change results in the last bits (trajectories must stay
reproducible and follow RVO2's operation order).
"""

from __future__ import annotations

from numba import njit

# cache=True (all three): the compiled code is kept in core/__pycache__, so a new process loads
# it instead of compiling the core again (about 10 s); _cache.py drops it when a source changes.
compiled = njit(cache=True)
"""For kernels that allocate arrays (they need numba's runtime, its default)."""

# _nrt=False: compiled without numba's runtime, so no reference counting is emitted in these
# functions, which are called once per agent, edge or line.
compiled_leaf = njit(cache=True, _nrt=False)  # type: ignore[call-overload]  # _nrt: not in stubs
"""For kernels that allocate nothing (numba refuses to compile an allocation in them)."""

# inline="always": numba splices the body into each caller, so these few-line helpers cost no
# call inside the inner loops.
compiled_inline = njit(cache=True, inline="always")
"""For few-line helpers called from inner loops."""
