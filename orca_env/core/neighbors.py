"""Neighbour search with RVO2's selection rules, on uniform grids (compiled with numba).

Agents: the ``max_neighbors`` nearest other agents with squared distance strictly below
``neighbor_dist**2``, kept sorted nearest first by insertion, the search radius shrinking to the
k-th distance once k are found (RVO2's ``insertAgentNeighbor``). Obstacles: every edge whose
squared distance to the agent is below ``range**2`` and whose outside face the agent is on
(``leftOf < 0``), sorted nearest first (``insertObstacleNeighbor``).

Agents sit in a uniform grid rebuilt every call instead of RVO2's agent k-d tree: it returns the
same set (the tree only prunes) and is cheaper to build; agents at exactly equal distance may come
out in another order than RVO2's. Obstacle edges are found by walking RVO2's own obstacle tree
(built once by :func:`orca_env.core.obstacles.prepare_obstacles`), because ties there are common
(an agent nearest a vertex is equally far from both its edges) and their order matters.
"""

from __future__ import annotations

import math

import numpy as np

from orca_env.core._jit import compiled, compiled_inline, compiled_leaf


@compiled
def build_agent_grid(
    positions: np.ndarray, neighbor_dist: float
) -> tuple[float, float, float, int, int, np.ndarray, np.ndarray, np.ndarray]:
    """Bin agents into square cells of about two agents each.

    Returns ``(x0, y0, cell, nx, ny, cell_start, order, sorted_positions)``: agents of cell
    ``c = gy * nx + gx`` are ``order[cell_start[c]:cell_start[c + 1]]``, and their positions are
    contiguous in ``sorted_positions`` at the same slots.
    """
    n = positions.shape[0]
    x_min, y_min, x_max, y_max = math.inf, math.inf, -math.inf, -math.inf
    for i in range(n):
        x_min = min(x_min, positions[i, 0])
        x_max = max(x_max, positions[i, 0])
        y_min = min(y_min, positions[i, 1])
        y_max = max(y_max, positions[i, 1])
    if n == 0:
        x_min = y_min = x_max = y_max = 0.0
    width, height = x_max - x_min, y_max - y_min
    cell = math.sqrt(2.0 * width * height / max(n, 1))
    cell = max(cell, 2.0 * max(width, height) / max(n, 1))
    if neighbor_dist > 0.0:
        cell = min(max(cell, neighbor_dist / 16.0), neighbor_dist)
    if not cell > 0.0:
        cell = 1.0
    max_cells = 16 * n + 64
    # Counted in floats: a tiny neighbor_dist over a wide area would overflow int64.
    while (width / cell + 1.0) * (height / cell + 1.0) > max_cells:
        cell *= 1.5
    nx = int(width / cell) + 1
    ny = int(height / cell) + 1
    cell_of = np.empty(n, dtype=np.int64)
    cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
    for i in range(n):
        gx = min(int((positions[i, 0] - x_min) / cell), nx - 1)
        gy = min(int((positions[i, 1] - y_min) / cell), ny - 1)
        c = gy * nx + gx
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(nx * ny):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    sorted_positions = np.empty((n, 2), dtype=np.float64)
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        sorted_positions[fill[c], 0] = positions[i, 0]
        sorted_positions[fill[c], 1] = positions[i, 1]
        fill[c] += 1
    return x_min, y_min, cell, nx, ny, cell_start, order, sorted_positions


@compiled_inline
def _insert_sorted(
    idx: np.ndarray, dist: np.ndarray, count: int, capacity: int, j: int, d: float
) -> int:
    """RVO2's insertion into a list sorted by distance; returns the new count."""
    if count < capacity:
        count += 1
    k = count - 1
    while k != 0 and d < dist[k - 1]:
        idx[k] = idx[k - 1]
        dist[k] = dist[k - 1]
        k -= 1
    idx[k] = j
    dist[k] = d
    return count


@compiled_inline
def ring_cells(cx: int, cy: int, r: int, nx: int, ny: int, cells: np.ndarray) -> int:
    """Write the grid cells of square ring ``r`` around cell (cx, cy), clipped to the nx x ny
    grid, into ``cells`` (at least 2 * (nx + ny) + 4 long), row by row, left to right; their
    count. Ring 0 is the cell itself."""
    count = 0
    for gy in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
        if gy == cy - r or gy == cy + r:  # a full row of the ring
            for gx in range(max(cx - r, 0), min(cx + r, nx - 1) + 1):
                cells[count] = gy * nx + gx
                count += 1
        else:  # its two side cells
            if cx - r >= 0:
                cells[count] = gy * nx + cx - r
                count += 1
            if cx + r < nx:
                cells[count] = gy * nx + cx + r
                count += 1
    return count


@compiled_inline
def ring_buffer(nx: int, ny: int) -> np.ndarray:
    """A buffer for :func:`ring_cells` on an nx x ny grid."""
    return np.empty(2 * (nx + ny) + 4, dtype=np.int64)


@compiled_inline
def rings_cover_grid(cx: int, cy: int, r: int, nx: int, ny: int) -> bool:
    """Whether the rings 0 to ``r`` around cell (cx, cy) cover the whole nx x ny grid."""
    return cx - r <= 0 and cy - r <= 0 and cx + r >= nx - 1 and cy + r >= ny - 1


@compiled_inline
def ring_reach(
    px: float, py: float, x0: float, y0: float, cell: float, cx: int, cy: int, r: int
) -> float:
    """m, a lower bound of the distance from (px, py) to anything outside the square of grid
    cells within ``r`` rings of cell (cx, cy) (a little short of it, against rounding)."""
    reach = min(
        px - (x0 + (cx - r) * cell),
        x0 + (cx + r + 1) * cell - px,
        py - (y0 + (cy - r) * cell),
        y0 + (cy + r + 1) * cell - py,
    )
    return reach - 1e-9 * cell


@compiled_inline
def nearest_agents_unless_tied(
    i: int,
    positions: np.ndarray,
    n: int,
    neighbor_dist: float,
    max_neighbors: int,
    nbr: np.ndarray,
    dist: np.ndarray,
) -> int:
    """Agent i's neighbours among the first ``n`` rows of ``positions`` by a scan of all of
    them, as :func:`agent_neighbors` finds them, or -1 where the scan cannot tell.

    :func:`agent_neighbors` returns the ``max_neighbors`` nearest with squared distance below
    ``neighbor_dist**2``, nearest first, equal distances in its grid's scan order. Without
    equal distances among the ``max_neighbors + 1`` nearest that order never matters, and the
    count k and ``nbr[:k]`` (``dist[:k]``) are its answer; with one, -1 (the caller falls back
    to the grid). ``nbr`` and ``dist`` need ``max_neighbors + 1`` entries. For small n (a
    robot's view), where building the grid costs more than the scan.
    """
    cap = max_neighbors + 1
    range_sq = neighbor_dist * neighbor_dist
    px, py = positions[i, 0], positions[i, 1]
    found = 0
    for j in range(n):
        if j == i:
            continue
        dx = px - positions[j, 0]
        dy = py - positions[j, 1]
        d = dx * dx + dy * dy
        if d < range_sq and (found < cap or d < dist[found - 1]):
            found = _insert_sorted(nbr, dist, found, cap, j, d)
    for k in range(found - 1):
        if dist[k] == dist[k + 1]:
            return -1
    return min(found, max_neighbors)


@compiled
def agent_neighbors(
    positions: np.ndarray, neighbor_dist: float, max_neighbors: int, only_agent: int = -1
) -> tuple[np.ndarray, np.ndarray]:
    """Every agent's neighbours: ``(idx, count)``, ``idx[i, :count[i]]`` nearest first.

    With ``only_agent >= 0`` only that agent's row is searched (the others stay empty).

    Scans square rings of grid cells around each agent's cell until everything outside the
    scanned square is at least the current search radius away. Written as one flat loop: in numba
    a call per agent or per cell that passes arrays costs more than the search itself.
    """
    n = positions.shape[0]
    k_cap = max(max_neighbors, 1)
    idx = np.full((n, k_cap), -1, dtype=np.int64)
    dist = np.empty(k_cap, dtype=np.float64)
    count = np.zeros(n, dtype=np.int64)
    if n == 0 or max_neighbors == 0 or not neighbor_dist > 0.0:
        return idx, count
    x0, y0, cell, nx, ny, cell_start, order, sorted_positions = build_agent_grid(
        positions, neighbor_dist
    )
    nbr = np.empty(k_cap, dtype=np.int64)
    for i in range(n):
        if only_agent >= 0 and i != only_agent:
            continue
        px, py = positions[i, 0], positions[i, 1]
        cx = min(max(int((px - x0) / cell), 0), nx - 1)
        cy = min(max(int((py - y0) / cell), 0), ny - 1)
        range_sq = neighbor_dist * neighbor_dist
        found = 0
        r = 0
        while True:
            # ring_cells' cells, enumerated in place: its buffer would cost the solver at
            # small N about 1 us a call (8 % at 12 agents).
            for gy in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
                full_row = gy == cy - r or gy == cy + r
                gx_lo = max(cx - r, 0)
                n_cols = min(cx + r, nx - 1) - gx_lo + 1 if full_row else 2
                for t in range(n_cols):
                    if full_row:
                        gx = gx_lo + t
                    else:
                        gx = cx - r if t == 0 else cx + r
                        if gx < 0 or gx >= nx:
                            continue
                    c = gy * nx + gx
                    for s in range(cell_start[c], cell_start[c + 1]):
                        j = order[s]
                        if j == i:
                            continue
                        dx = px - sorted_positions[s, 0]
                        dy = py - sorted_positions[s, 1]
                        d = dx * dx + dy * dy
                        if d < range_sq:
                            found = _insert_sorted(nbr, dist, found, max_neighbors, j, d)
                            if found == max_neighbors:
                                range_sq = dist[found - 1]
            if rings_cover_grid(cx, cy, r, nx, ny):
                break
            reach = ring_reach(px, py, x0, y0, cell, cx, cy, r)
            if reach > 0.0 and reach * reach >= range_sq:
                break
            r += 1
        count[i] = found
        for k in range(found):
            idx[i, k] = nbr[k]
    return idx, count


@compiled_leaf
def query_obstacle_neighbors(
    px: float,
    py: float,
    range_sq: float,
    points: np.ndarray,
    next_vertex: np.ndarray,
    tree_vertex: np.ndarray,
    tree_left: np.ndarray,
    tree_right: np.ndarray,
    tree_bounds: np.ndarray,
    stack: np.ndarray,
    sides: np.ndarray,
    nbr_idx: np.ndarray,
    nbr_dist: np.ndarray,
) -> int:
    """Fill ``nbr_idx[:k]`` with the visible edges in range of (px, py), nearest first.

    Walks RVO2's obstacle tree in RVO2's order (near side, this node, far side) so that edges at
    equal distance come out in RVO2's order too, skipping subtrees whose bounding box is out of
    range. ``stack`` (int64) and ``sides`` (float64) need len(tree_vertex) + 1 entries.
    """
    if tree_vertex.shape[0] == 0 or not _in_range(tree_bounds, 0, px, py, range_sq):
        return 0
    count = 0
    # Entries are 2 * node + phase; phase 1 means the near side is done, and ``sides`` keeps the
    # node's leftOf value for it.
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top] >> 1
        k = tree_vertex[node]
        ax, ay = points[k, 0], points[k, 1]
        b = next_vertex[k]
        ex, ey = points[b, 0] - ax, points[b, 1] - ay
        if stack[top] & 1 == 0:
            left_of = (ax - px) * ey - (ay - py) * ex
            sides[top] = left_of
            stack[top] = 2 * node + 1
            top += 1
            near = tree_left[node] if left_of >= 0.0 else tree_right[node]
            if near >= 0 and _in_range(tree_bounds, near, px, py, range_sq):
                stack[top] = 2 * near
                top += 1
            continue
        left_of = sides[top]
        length_sq = ex * ex + ey * ey
        # A split piece can round to zero length at map-size coordinates: no edge to add (its
        # left_of is 0), but the far side is still searched.
        if length_sq == 0.0 or left_of * left_of / length_sq < range_sq:
            if left_of < 0.0:
                # The agent is on the outside face of this edge: RVO2's insertObstacleNeighbor.
                r = ((px - ax) * ex + (py - ay) * ey) / length_sq
                if r < 0.0:
                    dx, dy = px - ax, py - ay
                elif r > 1.0:
                    dx, dy = px - points[b, 0], py - points[b, 1]
                else:
                    dx, dy = px - (ax + r * ex), py - (ay + r * ey)
                d = dx * dx + dy * dy
                if d < range_sq:
                    count = _insert_sorted(nbr_idx, nbr_dist, count, nbr_idx.shape[0], k, d)
            far = tree_right[node] if left_of >= 0.0 else tree_left[node]
            if far >= 0 and _in_range(tree_bounds, far, px, py, range_sq):
                stack[top] = 2 * far
                top += 1
    return count


@compiled_inline
def _in_range(bounds: np.ndarray, node: int, px: float, py: float, range_sq: float) -> bool:
    """Whether the subtree's bounding box comes closer to (px, py) than sqrt(range_sq)."""
    bx = max(bounds[node, 0] - px, px - bounds[node, 2], 0.0)
    by = max(bounds[node, 1] - py, py - bounds[node, 3], 0.0)
    return bx * bx + by * by < range_sq
