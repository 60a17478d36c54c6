"""Static obstacles as RVO2 sees them: validated polygons turned into a linked list of edges.

RVO2 stores every polygon vertex as an ``Obstacle`` that owns the edge to the next vertex, with the
edge's unit direction and whether the vertex is convex. When it builds its obstacle k-d tree it
also *splits* every edge that crosses the supporting line of the edge chosen at a tree node; the
split point becomes a new convex vertex. Those extra vertices change the ORCA lines an agent gets
near them, so :class:`PreparedObstacles` reproduces the same splits (in float64) to give exactly
the edge set RVO2 works with.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orca_env.core.constants import MAX_COORDINATE, MIN_EDGE_LENGTH, RVO_EPSILON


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

    @property
    def num_edges(self) -> int:
        """Number of directed edges the solver works with (after RVO2's splits)."""
        return int(self.points.shape[0])


def _left_of(a: NDArray, b: NDArray, c: NDArray) -> NDArray:
    """RVO2's ``leftOf(a, b, c) = det(a - c, b - a)``: positive when c lies left of a->b."""
    return (a[..., 0] - c[..., 0]) * (b[..., 1] - a[..., 1]) - (a[..., 1] - c[..., 1]) * (
        b[..., 0] - a[..., 0]
    )


def _segments_intersect(p1: NDArray, p2: NDArray, q1: NDArray, q2: NDArray) -> NDArray:
    """Whether closed segments p1-p2 and q1-q2 touch or cross (broadcasting over leading axes)."""
    d1 = _left_of(q1, q2, p1)
    d2 = _left_of(q1, q2, p2)
    d3 = _left_of(p1, p2, q1)
    d4 = _left_of(p1, p2, q2)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)

    def on_segment(a: NDArray, b: NDArray, c: NDArray, d: NDArray) -> NDArray:
        inside_box = (
            (np.minimum(a[..., 0], b[..., 0]) <= c[..., 0])
            & (c[..., 0] <= np.maximum(a[..., 0], b[..., 0]))
            & (np.minimum(a[..., 1], b[..., 1]) <= c[..., 1])
            & (c[..., 1] <= np.maximum(a[..., 1], b[..., 1]))
        )
        return (d == 0) & inside_box

    touching = (
        on_segment(q1, q2, p1, d1)
        | on_segment(q1, q2, p2, d2)
        | on_segment(p1, p2, q1, d3)
        | on_segment(p1, p2, q2, d4)
    )
    return proper | touching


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
            start, end = rel, np.roll(rel, -1, axis=0)
            a, b = np.triu_indices(k, 2)
            non_adjacent = ~((a == 0) & (b == k - 1))
            a, b = a[non_adjacent], b[non_adjacent]
            hits = _segments_intersect(start[a], end[a], start[b], end[b])
            if hits.any():
                e1, e2 = int(a[hits][0]), int(b[hits][0])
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
) -> tuple[list[list[float]], list[list[float]], list[int], list[int], list[bool]]:
    """RVO2's ``addObstacle``: one vertex record per input vertex, in input order."""
    points: list[list[float]] = []
    directions: list[list[float]] = []
    nxt: list[int] = []
    prv: list[int] = []
    convex: list[bool] = []
    for poly in polygons:
        k = poly.shape[0]
        first = len(points)
        for i in range(k):
            p_prev, p, p_next = poly[i - 1], poly[i], poly[(i + 1) % k]
            d = p_next - p
            points.append([float(p[0]), float(p[1])])
            directions.append((d / np.hypot(d[0], d[1])).tolist())
            nxt.append(first + (i + 1) % k)
            prv.append(first + (i - 1) % k)
            convex.append(k == 2 or float(_left_of(p_prev, p, p_next)) >= 0.0)
    return points, directions, nxt, prv, convex


def _split_counts(pts: NDArray, nxt: NDArray, ids: NDArray) -> tuple[NDArray, NDArray]:
    """For each candidate splitting edge in ``ids``: how many other edges go left and right."""
    a = pts[ids]
    b = pts[nxt[ids]]
    j1 = pts[ids]
    j2 = pts[nxt[ids]]
    left = np.empty(ids.size, dtype=np.int64)
    right = np.empty(ids.size, dtype=np.int64)
    chunk = 256
    for s in range(0, ids.size, chunk):
        ai, bi = a[s : s + chunk, None, :], b[s : s + chunk, None, :]
        l1 = _left_of(ai, bi, j1[None, :, :])
        l2 = _left_of(ai, bi, j2[None, :, :])
        goes_left = (l1 >= -RVO_EPSILON) & (l2 >= -RVO_EPSILON)
        goes_right = ~goes_left & (l1 <= RVO_EPSILON) & (l2 <= RVO_EPSILON)
        straddles = ~goes_left & ~goes_right
        rows = np.arange(min(chunk, ids.size - s))
        self_mask = np.zeros_like(goes_left)
        self_mask[rows, s + rows] = True
        left[s : s + chunk] = ((goes_left | straddles) & ~self_mask).sum(axis=1)
        right[s : s + chunk] = ((goes_right | straddles) & ~self_mask).sum(axis=1)
    return left, right


def _build_rvo2_obstacle_tree(
    points: list[list[float]],
    directions: list[list[float]],
    nxt: list[int],
    prv: list[int],
    convex: list[bool],
) -> tuple[list[int], list[int], list[int]]:
    """RVO2's ``buildObstacleTreeRecursive``: split edges in place and return the tree.

    At each node RVO2 picks the first edge minimising (max(left, right), min(left, right)) over
    the other edges' sides, then cuts every edge that straddles its supporting line; the cut
    point becomes a new convex vertex. Returns ``(node_vertex, node_left, node_right)``, node 0
    the root and -1 for no child. The neighbour query walks this tree in RVO2's order, which
    decides the order of edges at equal distance (an agent nearest a shared vertex), and that
    order changes which lines the "already covered" test drops.
    """
    node_vertex: list[int] = []
    node_left: list[int] = []
    node_right: list[int] = []
    # (edge ids, parent node, True when this is the parent's left child)
    stack: list[tuple[list[int], int, bool]] = [(list(range(len(points))), -1, True)]
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    nxt_arr = np.asarray(nxt, dtype=np.int64)
    while stack:
        ids, parent, is_left = stack.pop()
        if not ids:
            continue
        if len(points) != pts.shape[0]:  # splits happened: refresh the array views
            pts = np.asarray(points, dtype=np.float64)
            nxt_arr = np.asarray(nxt, dtype=np.int64)
        left, right = _split_counts(pts, nxt_arr, np.asarray(ids))
        key = np.maximum(left, right) * (len(ids) + 1) + np.minimum(left, right)
        i = ids[int(np.argmin(key))]
        node = len(node_vertex)
        node_vertex.append(i)
        node_left.append(-1)
        node_right.append(-1)
        if parent >= 0:
            (node_left if is_left else node_right)[parent] = node
        a, b = pts[i], pts[nxt[i]]
        left_ids: list[int] = []
        right_ids: list[int] = []
        ids_arr = np.asarray(ids)
        side1 = _left_of(a, b, pts[ids_arr])
        side2 = _left_of(a, b, pts[nxt_arr[ids_arr]])
        for j, l1, l2 in zip(ids, side1.tolist(), side2.tolist(), strict=True):
            if j == i:
                continue
            if l1 >= -RVO_EPSILON and l2 >= -RVO_EPSILON:
                left_ids.append(j)
            elif l1 <= RVO_EPSILON and l2 <= RVO_EPSILON:
                right_ids.append(j)
            else:
                j1, j2 = pts[j], pts[nxt[j]]
                ab = b - a
                t = (ab[0] * (j1 - a)[1] - ab[1] * (j1 - a)[0]) / (
                    ab[0] * (j1 - j2)[1] - ab[1] * (j1 - j2)[0]
                )
                split = j1 + t * (j2 - j1)
                new = len(points)
                j_next = nxt[j]
                points.append([float(split[0]), float(split[1])])
                directions.append(list(directions[j]))
                nxt.append(j_next)
                prv.append(j)
                convex.append(True)
                nxt[j] = new
                prv[j_next] = new
                if l1 > 0.0:
                    left_ids.append(j)
                    right_ids.append(new)
                else:
                    right_ids.append(j)
                    left_ids.append(new)
        # RVO2 builds the left subtree first; pushing right first pops left first.
        stack.append((right_ids, node, False))
        stack.append((left_ids, node, True))
    return node_vertex, node_left, node_right


def prepare_obstacles(
    obstacles: PreparedObstacles | Iterable[ArrayLike] = (), name: str = "obstacles"
) -> PreparedObstacles:
    """Validate polygons (see :func:`validate_polygon`) and build RVO2's edge list with its splits.

    The result is immutable and can be passed to every solver call. A plain sequence whose
    content was prepared recently is served from a small cache.

    Args:
        obstacles: a sequence of (K, 2) vertex arrays in metres, counter-clockwise; a
            :class:`PreparedObstacles` is returned unchanged.
        name: the argument name used in error messages.
    """
    if isinstance(obstacles, PreparedObstacles):
        return obstacles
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
            key = tuple((p.shape, p.astype(np.float64).tobytes()) for p in raw)
    except (TypeError, ValueError):
        pass
    cached = _PREPARED_CACHE.get(key) if key is not None else None
    if cached is not None:
        return cached
    polygons = tuple(validate_polygon(p, f"{name}[{k}]") for k, p in enumerate(items))
    prepared = _prepare(polygons)
    if key is not None:  # content that cannot be keyed (it validated anyway) is not cached
        if len(_PREPARED_CACHE) >= _CACHE_SIZE:
            _PREPARED_CACHE.pop(next(iter(_PREPARED_CACHE)))
        _PREPARED_CACHE[key] = prepared
    return prepared


_CACHE_SIZE = 16
_PREPARED_CACHE: dict[tuple, PreparedObstacles] = {}
"""Recently prepared (so already valid) obstacle sets by content: a plain sequence passed every
step costs a conversion and a dictionary look-up, not a validation and a tree build."""


def _prepare(polygons: tuple[NDArray[np.float64], ...]) -> PreparedObstacles:
    points, directions, nxt, prv, convex = _rvo2_edge_lists(polygons)
    tree = _build_rvo2_obstacle_tree(points, directions, nxt, prv, convex)
    point_array = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    direction_array = np.asarray(directions, dtype=np.float64).reshape(-1, 2)
    next_vertex = np.asarray(nxt, dtype=np.int64)
    prev_vertex = np.asarray(prv, dtype=np.int64)
    convex_array = np.asarray(convex, dtype=np.bool_)
    tree_vertex, tree_left, tree_right = (np.asarray(t, dtype=np.int64) for t in tree)
    bounds = _subtree_bounds(point_array, next_vertex, tree_vertex, tree_left, tree_right)
    for arr in (
        point_array,
        direction_array,
        next_vertex,
        prev_vertex,
        convex_array,
        tree_vertex,
        tree_left,
        tree_right,
        bounds,
    ):
        arr.setflags(write=False)
    return PreparedObstacles(
        polygons,
        point_array,
        direction_array,
        next_vertex,
        prev_vertex,
        convex_array,
        tree_vertex,
        tree_left,
        tree_right,
        bounds,
    )


def _subtree_bounds(
    points: NDArray[np.float64],
    next_vertex: NDArray[np.int64],
    tree_vertex: NDArray[np.int64],
    tree_left: NDArray[np.int64],
    tree_right: NDArray[np.int64],
) -> NDArray[np.float64]:
    """(M, 4) bounding box of the edges in each node's subtree."""
    m = tree_vertex.shape[0]
    a = points[tree_vertex]
    b = points[next_vertex[tree_vertex]]
    bounds = np.column_stack([np.minimum(a, b), np.maximum(a, b)]).reshape(m, 4)
    # Children are created after their parent, so a reverse sweep sees children first.
    for node in range(m - 1, -1, -1):
        for child in (tree_left[node], tree_right[node]):
            if child >= 0:
                bounds[node, :2] = np.minimum(bounds[node, :2], bounds[child, :2])
                bounds[node, 2:] = np.maximum(bounds[node, 2:], bounds[child, 2:])
    return bounds
