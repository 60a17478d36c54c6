"""Every number the core's results depend on, each defined once: RVO2's tolerance, the solver's
valid input ranges, its fallbacks' thresholds and the escape shares.

The modules that use a constant import it from here, and keep it importable under its old
place (``orca_env.core.obstacles.MAX_COORDINATE``, ``orca_env.core.solver.MAX_SPEED``, ...).
numba reads them as compile-time constants: changing one here recompiles the kernels (the
on-disk cache is dropped when any core source changes, see :mod:`orca_env.core._cache`).
"""

from __future__ import annotations

RVO_EPSILON = 1e-5
"""RVO2's one tolerance (its ``RVO_EPSILON``), used as RVO2 uses it, whatever the unit of the
compared value: determinants of two unit directions in the linear programs (no unit: lines
this close to parallel are treated as parallel), the "already covered" test of an obstacle
edge (m/s), and the left/right classification of edges in the obstacle tree (m^2). The same
value as RVO2, so that borderline cases branch the same way."""

MAX_COORDINATE = 1e7
"""m: the largest accepted |x| or |y| of an agent position or an obstacle vertex.

Large enough for projected map coordinates (UTM northings are below 1e7 m); float64 then still
resolves about 2e-9 m. Beyond it squared distances and RVO2's tree splits lose their meaning."""

MIN_EDGE_LENGTH = 1e-6
"""m: the shortest accepted obstacle edge. The solver divides by squared edge lengths (times
``1 / time_horizon_obst``), which must stay far from float64's underflow."""

MAX_SPEED = 1e6
"""m/s: the largest accepted ``max_speed`` and |component| of ``velocities`` and
``pref_velocities`` (see ``TIME_RANGE`` for why these bounds)."""

MAX_RADIUS = 1e6
"""m: the largest accepted ``radius`` (see ``TIME_RANGE`` for why these bounds)."""

TIME_RANGE = (1e-9, 1e9)
"""s: the accepted range of ``time_step``, ``time_horizon`` and ``time_horizon_obst``.

With positions within ``MAX_COORDINATE`` these bounds keep every product the kernel forms
(``distance / time``, ``time * speed``, their squares) far inside float64's range: without them
1e155 m/s overflows a square, a 1e170 s horizon underflows one to zero, and both broke the
solver with errors that named nothing."""

OBSTACLE_SLACK = 1e-6
"""m/s: how far a velocity may break a hard obstacle line before the stop fallback applies
(smaller violations are taken for rounding, see ``solver._stop_if_obstacles_broken``)."""

TINY_SPEED_SQ = 1e-290
"""(m/s)^2: below this squared speed the final speed-limit check compares lengths
(``math.hypot``) instead of squares. Squares of speeds under about 1e-154 m/s underflow, so a
1e-277 m/s preference would otherwise pass a zero ``max_speed``."""

COOPERATIVE_SHARE = 0.5
"""The part of the escape vector u an agent takes against a neighbour that also runs ORCA
(ORCA's reciprocity: each of the two takes half)."""

NONCOOPERATIVE_SHARE = 1.0
"""The part of u an agent takes against a neighbour that does not react (the paper's Eq. 5).
The kernel counts a neighbour as non-cooperative when its share is at least this value."""

RVO2_TREE_MAX_EDGES = 1000
"""Edges (input vertices): up to this many, ``prepare_obstacles(tree="auto")`` builds RVO2's exact
obstacle tree; above it, the sampled one (``tree="fast"``). RVO2's split choice tests every edge
of a node against every other, O(E^3) for a convex polygon (whose tree is a chain): compiled, a
1,000-vertex convex polygon takes about 0.6 s, and the time grows eightfold per doubling. Every
built-in scene and RVO2 example has at most a few dozen edges."""

FAST_TREE_CANDIDATES = 32
"""Split candidates per node of the fast obstacle tree: this many edges, evenly spaced in the
node's edge order, are scored by RVO2's rule (the fewest edges on the larger side, splits
counting on both). A node with at most this many edges gets RVO2's exact choice, so on maps of
at most this many edges the fast tree is RVO2's."""

FAST_TREE_SAMPLE = 512
"""Edges the fast obstacle tree scores each candidate against: this many, evenly spaced in the
node's edge order (all of them in a smaller node). Without the sample a convex polygon, whose
tree is a chain of E nodes, costs E^2 x ``FAST_TREE_CANDIDATES``."""

PAPER_WHEEL_MASS = 0.2
"""kg: the mass of one wheel of the paper's robots (its section 3.1)."""
PAPER_WHEEL_INERTIA = 9e-5
"""kg m^2: the principal moment of inertia of one wheel (the paper's section 3.1)."""
PAPER_MAX_TORQUE = 10.0
"""N m: the maximum motor torque (the paper's section 3.1)."""
PAPER_ROBOT_MASS = 1.1
"""kg: the mass of the whole robot (the paper's section 3.1)."""
PAPER_WHEEL_RADIUS = (2.0 * PAPER_WHEEL_INERTIA / PAPER_WHEEL_MASS) ** 0.5
"""m: 0.03, the radius of a solid disc of the wheel's mass and moment of inertia
(I = m r^2 / 2); the paper does not give it."""
PAPER_MAX_WHEEL_ACCEL = PAPER_MAX_TORQUE / (
    PAPER_WHEEL_RADIUS * (PAPER_ROBOT_MASS / 2.0 + PAPER_WHEEL_INERTIA / PAPER_WHEEL_RADIUS**2)
)
"""m/s^2: about 513, the largest rim acceleration of a wheel: its torque tau drives half the
robot's mass plus its own inertia, tau / r = (M / 2 + I / r^2) a (docs/environment.md)."""
