"""Static obstacles as RVO2 sees them: validated polygons turned into a linked list of edges.

RVO2 stores every polygon vertex as an ``Obstacle`` that owns the edge to the next vertex, with the
edge's unit direction and whether the vertex is convex. When it builds its obstacle k-d tree it
also *splits* every edge that crosses the supporting line of the edge chosen at a tree node; the
split point becomes a new convex vertex. Those extra vertices change the ORCA lines an agent gets
near them, so :class:`PreparedObstacles` reproduces the same splits (in float64) to give exactly
the edge set RVO2 works with.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orca_env.core._jit import compiled, compiled_inline, compiled_leaf
from orca_env.core.constants import (
    FAST_TREE_CANDIDATES,
    FAST_TREE_SAMPLE,
    MAX_COORDINATE,
    MIN_EDGE_LENGTH,
    RVO2_TREE_MAX_EDGES,
    RVO_EPSILON,
)

TREE_BUILDS = ("auto", "rvo2", "fast")
"""The values of ``prepare_obstacles(tree=...)``: see :func:`prepare_obstacles`."""


@dataclass(frozen=True, eq=False)
class PreparedObstacles:
    """Obstacle edges ready for the solver; build once with :func:`prepare_obstacles`, reuse freely.

    Vertex ``k`` owns the edge from ``points[k]`` to ``points[next_vertex[k]]``.

    Attributes:
        polygons: the validated input polygons, each a read-only (K, 2) array in metres.
        points: (M, 2) vertex positions, metres; M >= the input vertex count because of splits.
        directions: (M, 2) unit direction of the edge each vertex owns.
        next_vertex: (M,) index of the following vertex.
        prev_vertex: (M,) index of the preceding vertex.
        convex: (M,) whether the vertex is convex (always True for segments and split points).
        tree_vertex, tree_left, tree_right: (M,) RVO2's obstacle k-d tree; node 0 is the root,
            ``tree_vertex[node]`` the edge splitting it, -1 marks a missing child.
        tree_bounds: (M, 4) ``(x_min, y_min, x_max, y_max)`` of every edge in a node's subtree,
            so the query can skip subtrees out of range (RVO2 has no such bounds; skipping a
            subtree that holds nothing in range leaves the result and its order unchanged).
        tree_build: how the tree chose its splits: ``"rvo2"`` (RVO2's exact choice) or
            ``"fast"`` (sampled candidates, see :func:`prepare_obstacles`).
    """

    polygons: tuple[NDArray[np.float64], ...]
    points: NDArray[np.float64]
    directions: NDArray[np.float64]
    next_vertex: NDArray[np.int64]
    prev_vertex: NDArray[np.int64]
    convex: NDArray[np.bool_]
    tree_vertex: NDArray[np.int64]
    tree_left: NDArray[np.int64]
    tree_right: NDArray[np.int64]
    tree_bounds: NDArray[np.float64]
    tree_build: str = "rvo2"

    @property
    def num_edges(self) -> int:
        """Number of directed edges the solver works with (after RVO2's splits)."""
        return int(self.points.shape[0])


def _left_of(a: NDArray, b: NDArray, c: NDArray) -> NDArray:
    """RVO2's ``leftOf(a, b, c) = det(a - c, b - a)``: positive when c lies left of a->b."""
    return (a[..., 0] - c[..., 0]) * (b[..., 1] - a[..., 1]) - (a[..., 1] - c[..., 1]) * (
        b[..., 0] - a[..., 0]
    )


@compiled_inline
def _left_of_xy(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    """:func:`_left_of` on coordinates, the same operations in the same order."""
    return (ax - cx) * (by - ay) - (ay - cy) * (bx - ax)


@compiled_inline
def _on_segment(points: np.ndarray, a: int, b: int, c: int, det: float) -> bool:
    """Whether point c lies on the closed segment a-b, given ``det = leftOf(a, b, c)``."""
    return (
        det == 0.0
        and min(points[a, 0], points[b, 0]) <= points[c, 0] <= max(points[a, 0], points[b, 0])
        and min(points[a, 1], points[b, 1]) <= points[c, 1] <= max(points[a, 1], points[b, 1])
    )


@compiled_leaf
def _first_crossing(rel: np.ndarray) -> tuple[int, int]:
    """The first pair (a, b), a < b - 1 in row order, of non-adjacent edges of the closed polygon
    ``rel`` (K, 2) that touch or cross; (-1, -1) when none do. Edge k runs from vertex k to
    vertex k + 1 (mod K)."""
    k = rel.shape[0]
    for a in range(k):
        a2 = (a + 1) % k
        for b in range(a + 2, k):
            if a == 0 and b == k - 1:
                continue
            b2 = (b + 1) % k
            d1 = _left_of_xy(rel[b, 0], rel[b, 1], rel[b2, 0], rel[b2, 1], rel[a, 0], rel[a, 1])
            d2 = _left_of_xy(rel[b, 0], rel[b, 1], rel[b2, 0], rel[b2, 1], rel[a2, 0], rel[a2, 1])
            d3 = _left_of_xy(rel[a, 0], rel[a, 1], rel[a2, 0], rel[a2, 1], rel[b, 0], rel[b, 1])
            d4 = _left_of_xy(rel[a, 0], rel[a, 1], rel[a2, 0], rel[a2, 1], rel[b2, 0], rel[b2, 1])
            if (
                (d1 * d2 < 0.0 and d3 * d4 < 0.0)
                or _on_segment(rel, b, b2, a, d1)
                or _on_segment(rel, b, b2, a2, d2)
                or _on_segment(rel, a, a2, b, d3)
                or _on_segment(rel, a, a2, b2, d4)
            ):
                return a, b
    return -1, -1


def validate_polygon(vertices: ArrayLike, name: str = "obstacles[0]") -> NDArray[np.float64]:
    """Check one obstacle polygon and return it as a read-only (K, 2) float64 array.

    Accepted: K >= 2 finite vertices (real numbers, not bools or strings) with |x|, |y| <=
    ``MAX_COORDINATE`` (1e7 m), counter-clockwise (RVO2's convention: agents stay outside),
    no repeated consecutive vertex, every edge at least ``MIN_EDGE_LENGTH`` (1e-6 m) long, no two
    non-adjacent edges touching. K = 2 is a segment that blocks from both sides. Orientation,
    area and intersections are computed relative to the first vertex, so a 1 cm polygon at map
    coordinates (4e6 m) is judged as exactly as one at the origin.

    Raises:
        ValueError: naming ``name`` and what is wrong. Clockwise polygons are rejected rather than
            silently reversed, because RVO2 reads a clockwise polygon as an enclosure with agents
            inside; give the vertices counter-clockwise, or build walls from 2-vertex segments.
    """
    try:
        raw = np.asarray(vertices)
        if raw.dtype.kind not in "fiu":
            raise TypeError(f"dtype {raw.dtype}")
        poly = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: vertices must be real numbers of shape (K, 2): {exc}") from None
    if poly.ndim != 2 or poly.shape[1] != 2:
        raise ValueError(f"{name}: vertices must have shape (K, 2), got {poly.shape}")
    k = poly.shape[0]
    if k < 2:
        raise ValueError(f"{name}: a polygon needs at least 2 vertices, got {k}")
    if not np.isfinite(poly).all():
        raise ValueError(f"{name}: vertices contain NaN or infinite values")
    if np.abs(poly).max() > MAX_COORDINATE:
        raise ValueError(
            f"{name}: vertex coordinates must be within +-{MAX_COORDINATE:g} m, "
            f"got {float(np.abs(poly).max()):g}"
        )
    following = np.roll(poly, -1, axis=0) if k > 2 else poly[1:]
    current = poly if k > 2 else poly[:1]
    repeated = np.flatnonzero((following == current).all(axis=1))
    if repeated.size:
        j = int(repeated[0])
        raise ValueError(
            f"{name}: vertex {j} and the next one are the same point {poly[j].tolist()}"
        )
    edge = following - current
    lengths = np.hypot(edge[:, 0], edge[:, 1])
    short = np.flatnonzero(lengths < MIN_EDGE_LENGTH)
    if short.size:
        j = int(short[0])
        raise ValueError(
            f"{name}: edge {j} is {float(lengths[j]):.3g} m long; edges must be at least "
            f"{MIN_EDGE_LENGTH:g} m"
        )
    if k > 2:
        # Relative to vertex 0: for a small polygon far from the origin the differences are
        # exact (Sterbenz), while products of absolute coordinates would cancel catastrophically.
        rel = poly - poly[0]
        x, y = rel[:, 0], rel[:, 1]
        twice_area = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
        if (_left_of(rel[0], rel[1], rel[2:]) == 0.0).all():
            raise ValueError(f"{name}: the polygon has zero area (all vertices collinear)")
        if k > 3:
            e1, e2 = _first_crossing(rel)
            if e1 >= 0:
                raise ValueError(
                    f"{name}: the polygon is self-intersecting (edges {e1} and {e2} meet)"
                )
        if twice_area <= 0.0:
            raise ValueError(
                f"{name}: the polygon is clockwise; give its vertices counter-clockwise "
                "(RVO2's convention for solid obstacles), or use 2-vertex segments for walls"
            )
    poly.setflags(write=False)
    return poly


def _rvo2_edge_lists(
    polygons: Sequence[NDArray[np.float64]],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray]:
    """RVO2's ``addObstacle``: one vertex record per input vertex, in input order.

    Returns (points (M, 2), directions (M, 2), next (M,), previous (M,), convex (M,)) as fresh
    writable arrays, M the total vertex count.
    """
    if not polygons:
        return (
            np.empty((0, 2)),
            np.empty((0, 2)),
            np.empty(0, dtype=np.int64),
            np.empty(0, dtype=np.int64),
            np.empty(0, dtype=np.bool_),
        )
    sizes = np.array([poly.shape[0] for poly in polygons], dtype=np.int64)
    first = np.repeat(np.cumsum(sizes) - sizes, sizes)
    size = np.repeat(sizes, sizes)
    index = np.arange(first.size, dtype=np.int64)
    local = index - first
    nxt = first + (local + 1) % size
    prv = first + (local - 1) % size
    points = np.concatenate(polygons).astype(np.float64)
    d = points[nxt] - points
    directions = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    convex = (size == 2) | (_left_of(points[prv], points, points[nxt]) >= 0.0)
    return points, directions, nxt, prv, convex


@compiled
def _grown(a: np.ndarray, rows: int) -> np.ndarray:
    """A copy of ``a`` with room for ``rows`` rows (the rows beyond ``a``'s are undefined)."""
    out = np.empty((rows,) + a.shape[1:], dtype=a.dtype)  # noqa: RUF005  # numba: no starred
    out[: a.shape[0]] = a
    return out


_SCORE_BLOCK = 64
"""Edges scored between two checks of the early stop in :func:`_choose_split` (a stop checked
less often only costs work: the counts only grow)."""


@compiled_leaf
def _choose_split(
    points: np.ndarray,
    nxt: np.ndarray,
    ids: np.ndarray,
    start: int,
    m: int,
    candidates: int,
    sample: int,
    ends: np.ndarray,
) -> int:
    """Position in ``ids[start:start + m]`` of the edge to split the node on, by RVO2's rule.

    RVO2 scores an edge by the other edges' sides of its line (one that straddles counts on
    both) and takes the first edge with the smallest (larger side, smaller side); with
    ``candidates`` and ``sample`` 0 this is that choice. ``sample`` > 0 scores against only that
    many edges, evenly spaced, and ``candidates`` > 0 scores only that many of those, evenly
    spaced (all edges when the node has no more). A score stops, as RVO2's does, once it is no
    better than the best so far; the search stops at a score no edge can beat. ``ends`` is
    (4, >= m) scratch for the scored edges' end points.
    """
    p = m if sample <= 0 or m <= sample else sample
    for s in range(p):
        j = ids[start + (s if p == m else (s * m) // p)]
        k = nxt[j]
        ends[0, s], ends[1, s] = points[j, 0], points[j, 1]
        ends[2, s], ends[3, s] = points[k, 0], points[k, 1]
    tries = p if candidates <= 0 or p <= candidates else candidates
    best = 0
    best_max = p
    best_min = p
    floor_max = p // 2  # each other edge counts on a side: max >= ceil((p - 1) / 2)
    floor_min = (p - 1) // 2
    for c in range(tries):
        ci = c if tries == p else (c * p) // tries
        ax, ay, bx, by = ends[0, ci], ends[1, ci], ends[2, ci], ends[3, ci]
        left = 0
        right = 0
        for block in range(0, p, _SCORE_BLOCK):
            stop = min(block + _SCORE_BLOCK, p)
            for s in range(block, stop):
                l1 = _left_of_xy(ax, ay, bx, by, ends[0, s], ends[1, s])
                l2 = _left_of_xy(ax, ay, bx, by, ends[2, s], ends[3, s])
                goes_left = (l1 >= -RVO_EPSILON) & (l2 >= -RVO_EPSILON)
                goes_right = ~goes_left & (l1 <= RVO_EPSILON) & (l2 <= RVO_EPSILON)
                left += np.int64(~goes_right)  # type: ignore[assignment]  # numba: int64
                right += np.int64(~goes_left)  # type: ignore[assignment]
            if block <= ci < stop:
                left -= 1  # the edge itself: its ends are exactly on its line, so it went left
            hi, lo = max(left, right), min(left, right)
            if hi > best_max or (hi == best_max and lo >= best_min):
                break
        hi, lo = max(left, right), min(left, right)
        if hi < best_max or (hi == best_max and lo < best_min):
            best, best_max, best_min = ci, hi, lo
            if best_max == floor_max and best_min == floor_min:
                break
    return best if p == m else (best * m) // p


@compiled
def _build_tree(
    points: np.ndarray,
    directions: np.ndarray,
    nxt: np.ndarray,
    prv: np.ndarray,
    convex: np.ndarray,
    candidates: int,
    sample: int,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]:
    """RVO2's ``buildObstacleTreeRecursive``, splitting edges as it goes.

    At each node the edge chosen by :func:`_choose_split` (RVO2's choice when ``candidates`` is
    0) splits the others: an edge with both ends at most ``RVO_EPSILON`` right of its line
    goes left, one with both ends at most that far left goes right, and one that straddles is
    cut at the line, the cut point becoming a new convex vertex. Nodes are numbered in RVO2's
    order (depth first, left subtree first), node 0 the root, -1 for a missing child.

    Returns the edge arrays with the split vertices appended (points, directions, next,
    previous, convex) and the tree (node vertex, left child, right child).
    """
    count = points.shape[0]
    cap = max(count, 1)
    node_vertex = np.empty(cap, dtype=np.int64)
    node_left = np.empty(cap, dtype=np.int64)
    node_right = np.empty(cap, dtype=np.int64)
    # Pending nodes: their edges lie in ``ids`` in consecutive blocks, the last pushed block
    # last, so a popped node's children can be written over its own block.
    ids = np.arange(cap)
    to_left = np.empty(cap, dtype=np.int64)
    to_right = np.empty(cap, dtype=np.int64)
    task_start = np.empty(cap + 1, dtype=np.int64)
    task_size = np.empty(cap + 1, dtype=np.int64)
    task_parent = np.empty(cap + 1, dtype=np.int64)
    task_is_left = np.empty(cap + 1, dtype=np.bool_)
    ends = np.empty((4, cap))
    tasks = 0
    if count > 0:
        task_start[0], task_size[0], task_parent[0], task_is_left[0] = 0, count, -1, True
        tasks = 1
    nodes = 0
    while tasks > 0:
        tasks -= 1
        start, m = task_start[tasks], task_size[tasks]
        parent, is_left = task_parent[tasks], task_is_left[tasks]
        split = _choose_split(
            points=points,
            nxt=nxt,
            ids=ids,
            start=start,
            m=m,
            candidates=candidates,
            sample=sample,
            ends=ends,
        )
        i = ids[start + split]
        node = nodes
        nodes += 1
        node_vertex[node] = i
        node_left[node] = -1
        node_right[node] = -1
        if parent >= 0:
            if is_left:
                node_left[parent] = node
            else:
                node_right[parent] = node
        ax, ay = points[i, 0], points[i, 1]
        bx, by = points[nxt[i], 0], points[nxt[i], 1]
        n_left = 0
        n_right = 0
        for jj in range(m):
            j = ids[start + jj]
            if j == i:
                continue
            j_next = nxt[j]
            j1x, j1y = points[j, 0], points[j, 1]
            j2x, j2y = points[j_next, 0], points[j_next, 1]
            l1 = _left_of_xy(ax, ay, bx, by, j1x, j1y)
            l2 = _left_of_xy(ax, ay, bx, by, j2x, j2y)
            if l1 >= -RVO_EPSILON and l2 >= -RVO_EPSILON:
                to_left[n_left] = j
                n_left += 1
            elif l1 <= RVO_EPSILON and l2 <= RVO_EPSILON:
                to_right[n_right] = j
                n_right += 1
            else:
                if count == cap:  # room for twice the edges in every per-edge array
                    cap *= 2
                    points, directions = _grown(points, cap), _grown(directions, cap)
                    nxt, prv, convex = _grown(nxt, cap), _grown(prv, cap), _grown(convex, cap)
                    node_vertex, node_left = _grown(node_vertex, cap), _grown(node_left, cap)
                    node_right, ids = _grown(node_right, cap), _grown(ids, cap)
                    to_left, to_right = _grown(to_left, cap), _grown(to_right, cap)
                    task_start, task_size = _grown(task_start, cap + 1), _grown(task_size, cap + 1)
                    task_parent = _grown(task_parent, cap + 1)
                    task_is_left = _grown(task_is_left, cap + 1)
                    ends = np.empty((4, cap))
                abx, aby = bx - ax, by - ay
                t = (abx * (j1y - ay) - aby * (j1x - ax)) / (abx * (j1y - j2y) - aby * (j1x - j2x))
                new = count
                count += 1
                points[new, 0] = j1x + t * (j2x - j1x)
                points[new, 1] = j1y + t * (j2y - j1y)
                directions[new, 0] = directions[j, 0]
                directions[new, 1] = directions[j, 1]
                nxt[new] = j_next
                prv[new] = j
                convex[new] = True
                nxt[j] = new
                prv[j_next] = new
                if l1 > 0.0:
                    to_left[n_left] = j
                    to_right[n_right] = new
                else:
                    to_right[n_right] = j
                    to_left[n_left] = new
                n_left += 1
                n_right += 1
        # RVO2 builds the left subtree first: the left block goes on top of the stack.
        ids[start : start + n_right] = to_right[:n_right]
        ids[start + n_right : start + n_right + n_left] = to_left[:n_left]
        if n_right > 0:
            task_start[tasks], task_size[tasks] = start, n_right
            task_parent[tasks], task_is_left[tasks] = node, False
            tasks += 1
        if n_left > 0:
            task_start[tasks], task_size[tasks] = start + n_right, n_left
            task_parent[tasks], task_is_left[tasks] = node, True
            tasks += 1
    return (
        points[:count].copy(),
        directions[:count].copy(),
        nxt[:count].copy(),
        prv[:count].copy(),
        convex[:count].copy(),
        node_vertex[:nodes].copy(),
        node_left[:nodes].copy(),
        node_right[:nodes].copy(),
    )


def prepare_obstacles(
    obstacles: PreparedObstacles | Iterable[ArrayLike] = (),
    name: str = "obstacles",
    tree: str = "auto",
) -> PreparedObstacles:
    """Validate polygons (see :func:`validate_polygon`) and build RVO2's edge list with its splits.

    The result is immutable and can be passed to every solver call. A plain sequence whose
    content was prepared recently is served from a small cache.

    Args:
        obstacles: a sequence of (K, 2) vertex arrays in metres, counter-clockwise; a
            :class:`PreparedObstacles` is returned unchanged (whatever ``tree`` says).
        name: the argument name used in error messages.
        tree: how the obstacle k-d tree chooses its splits. ``"rvo2"``: RVO2's exact choice,
            which tests every edge of a node against every other (O(E^2) per node, O(E^3) for
            a convex polygon); the solver then matches RVO2. ``"fast"``: RVO2's rule applied to
            ``FAST_TREE_CANDIDATES`` (32) evenly spaced edges of each node (RVO2's exact choice
            in nodes of at most 32 edges). Either tree gives an exact obstacle query; the trees
            differ only in where edges are split and in the order of edges at equal distance.
            ``"auto"`` (default): ``"rvo2"`` up to ``RVO2_TREE_MAX_EDGES`` (1,000) input
            vertices, ``"fast"`` above.
    """
    if isinstance(obstacles, PreparedObstacles):
        return obstacles
    if tree not in TREE_BUILDS:
        raise ValueError(f"tree must be one of {', '.join(map(repr, TREE_BUILDS))}, got {tree!r}")
    if type(obstacles) in (list, tuple) and not obstacles:
        return empty_obstacles()
    if isinstance(obstacles, np.ndarray) and obstacles.ndim == 2:
        raise ValueError(f"{name} must be a sequence of (K, 2) polygons, not one (K, 2) array")
    try:
        items = list(obstacles)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of (K, 2) vertex arrays") from None
    key: tuple | None = None  # None: validation below says what is wrong
    try:
        raw = [np.asarray(p) for p in items]
        if all(p.dtype.kind in "fiu" for p in raw):  # no strings or bools served from the cache
            build = _resolve(tree, sum(p.shape[0] if p.ndim else 0 for p in raw))
            key = (build, *((p.shape, p.astype(np.float64, copy=False).tobytes()) for p in raw))
    except (TypeError, ValueError):
        pass
    if key is not None:
        with _CACHE_LOCK:
            cached = _PREPARED_CACHE.get(key)
        if cached is not None:
            return cached
    polygons = tuple(validate_polygon(p, f"{name}[{k}]") for k, p in enumerate(items))
    prepared = _prepare(polygons, _resolve(tree, sum(p.shape[0] for p in polygons)))
    if key is not None:  # content that cannot be keyed (it validated anyway) is not cached
        with _CACHE_LOCK:
            while len(_PREPARED_CACHE) >= _CACHE_SIZE:
                del _PREPARED_CACHE[next(iter(_PREPARED_CACHE))]
            _PREPARED_CACHE[key] = prepared
    return prepared


def _resolve(tree: str, num_edges: int) -> str:
    """The build ``tree`` (see :func:`prepare_obstacles`) means for a map of ``num_edges``."""
    if tree != "auto":
        return tree
    return "rvo2" if num_edges <= RVO2_TREE_MAX_EDGES else "fast"


_CACHE_SIZE = 16
_CACHE_LOCK = threading.Lock()
"""Held for every look-up and insertion: the solver may be called from several threads."""
_PREPARED_CACHE: dict[tuple, PreparedObstacles] = {}
"""Recently prepared (so already valid) obstacle sets by tree build and content: a plain sequence
passed every step costs a conversion and a dictionary look-up, not a validation and a tree
build."""


def _prepare(polygons: tuple[NDArray[np.float64], ...], tree: str) -> PreparedObstacles:
    """Edge list and obstacle tree of validated polygons; ``tree`` is ``"rvo2"`` or ``"fast"``."""
    fast = tree == "fast"
    arrays = _build_tree(
        *_rvo2_edge_lists(polygons),
        candidates=FAST_TREE_CANDIDATES if fast else 0,
        sample=FAST_TREE_SAMPLE if fast else 0,
    )
    points, directions, next_vertex, prev_vertex, convex, tree_vertex, tree_left, tree_right = (
        arrays
    )
    bounds = _subtree_bounds(points, next_vertex, tree_vertex, tree_left, tree_right)
    for arr in (*arrays, bounds):
        arr.setflags(write=False)
    return PreparedObstacles(
        polygons,
        points,
        directions,
        next_vertex,
        prev_vertex,
        convex,
        tree_vertex,
        tree_left,
        tree_right,
        bounds,
        tree,
    )


@compiled_inline
def _lower(a: float, b: float) -> float:
    """``np.minimum(a, b)`` of two numbers (b on a tie, so the sign of a zero is numpy's)."""
    return a if a < b else b


@compiled_inline
def _upper(a: float, b: float) -> float:
    """``np.maximum(a, b)`` of two numbers (b on a tie)."""
    return a if a > b else b


@compiled
def _subtree_bounds(
    points: np.ndarray,
    next_vertex: np.ndarray,
    tree_vertex: np.ndarray,
    tree_left: np.ndarray,
    tree_right: np.ndarray,
) -> np.ndarray:
    """(M, 4) bounding box ``(x_min, y_min, x_max, y_max)`` of the edges in each node's subtree."""
    m = tree_vertex.shape[0]
    bounds = np.empty((m, 4))
    # Children are created after their parent, so a reverse sweep sees children first.
    for node in range(m - 1, -1, -1):
        a = tree_vertex[node]
        b = next_vertex[a]
        for axis in range(2):
            bounds[node, axis] = _lower(points[a, axis], points[b, axis])
            bounds[node, 2 + axis] = _upper(points[a, axis], points[b, axis])
        for child in (tree_left[node], tree_right[node]):
            if child >= 0:
                for axis in range(2):
                    bounds[node, axis] = _lower(bounds[node, axis], bounds[child, axis])
                    bounds[node, 2 + axis] = _upper(bounds[node, 2 + axis], bounds[child, 2 + axis])
    return bounds


_NO_OBSTACLES: PreparedObstacles | None = None


def empty_obstacles() -> PreparedObstacles:
    """The prepared empty obstacle set, one object, returned for an empty list or tuple.

    Built on first use rather than at import: building it loads the compiled kernels, which
    would add about 0.3 s to ``import orca_env``.
    """
    global _NO_OBSTACLES
    if _NO_OBSTACLES is None:
        with _CACHE_LOCK:
            if _NO_OBSTACLES is None:
                _NO_OBSTACLES = _prepare((), "rvo2")
    return _NO_OBSTACLES
