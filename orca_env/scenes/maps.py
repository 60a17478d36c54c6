"""Occupancy-grid maps as static obstacles: read a map, turn its blocked cells into polygons,
find the free cells a robot can reach.

Two formats: a ROS ``map_server`` map (a YAML file naming a PNG/PGM image, with its resolution,
origin, thresholds and ``negate``; :func:`read_ros_map`) and the Moving AI ``.map`` grid of the
multi-agent path-finding benchmarks (:func:`read_movingai_map`). Both give an
:class:`OccupancyGrid`; :func:`grid_polygons` turns its blocked cells into counter-clockwise
polygons (RVO2's convention for solid obstacles) and :func:`free_region` gives the free cells
where random starts and goals are drawn. The loader reads a scene's ``[map]`` table with
:func:`load_map_obstacles`; docs/environment.md (maps) documents the semantics.

The conversion: each 4-connected block of blocked cells with no enclosed free cells (a hole is
cut open along a grid column through it, so a block with holes becomes several polygons that
share the cut edges) is traced by scikit-image's ``measure.find_contours``; the trace runs
through the midpoints between blocked and free cell centres, and every diagonal step of it is
put back on the cells' corner, so the polygon is the exact outline of the cells. Scikit-image's
``measure.approximate_polygon`` (Douglas-Peucker) then simplifies the outline within
``tolerance`` (m). Every polygon is validated as a hand-written one is
(:func:`orca_env.core.obstacles.validate_polygon`).
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage  # type: ignore[import-untyped]

from orca_env.core.obstacles import validate_polygon
from orca_env.scenes.spec import FreeRegion

ROS_FIELDS = ("image", "resolution", "origin", "occupied_thresh", "free_thresh", "negate")
"""The fields a ROS ``map_server`` YAML must have (``mode`` is optional, ``trinary``)."""
ROS_MODES = ("trinary", "scale")
"""The ``mode`` values read (``scale`` as ``trinary``: cells between the thresholds are
unknown); ``raw`` is rejected."""
UNKNOWN_CELLS = ("blocked", "free")
"""What the unknown cells of a ROS map are: the ``[map] unknown`` field."""
MOVINGAI_FREE = frozenset(".GS")
"""Moving AI terrain a robot may enter: ``.`` and ``G`` (ground), ``S`` (swamp)."""
MOVINGAI_BLOCKED = frozenset("@OTW")
"""Moving AI terrain that is blocked: ``@`` and ``O`` (out of bounds), ``T`` (trees), ``W``
(water, which ground units cannot enter)."""
FREE, OCCUPIED, UNKNOWN = 0, 100, -1
"""The cell values of :attr:`OccupancyGrid.cells`, as ROS's ``OccupancyGrid`` message has them."""
_MAX_CELLS = 25_000_000
"""The most cells a map may have (a 5,000 x 5,000 grid)."""


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A map as cells.

    Attributes:
        cells: (H, W) int8, ``FREE`` (0), ``OCCUPIED`` (100) or ``UNKNOWN`` (-1); row 0 is the
            top row of the image or file (largest y), column 0 the left (smallest x).
        resolution: m, the side of a cell.
        origin: (x, y) m, the lower-left corner of the bottom-left cell.
        source: the file the cells came from.
    """

    cells: NDArray[np.int8]
    resolution: float
    origin: tuple[float, float]
    source: str

    def blocked(self, unknown: str = "blocked") -> NDArray[np.bool_]:
        """(H, W) bool: occupied cells, and unknown ones unless ``unknown == "free"``."""
        if unknown not in UNKNOWN_CELLS:
            raise ValueError(f"unknown must be one of {', '.join(UNKNOWN_CELLS)}, got {unknown!r}")
        return self.cells != FREE if unknown == "blocked" else self.cells == OCCUPIED

    @property
    def bounds(self) -> NDArray[np.float64]:
        """(4,) ``(x_min, y_min, x_max, y_max)`` of the map, m."""
        h, w = self.cells.shape
        x0, y0 = self.origin
        return np.array([x0, y0, x0 + w * self.resolution, y0 + h * self.resolution])


def _require_skimage() -> Any:
    try:
        from skimage import measure
    except ImportError:  # pragma: no cover - scikit-image is a core dependency
        raise ImportError(
            "map scenes need scikit-image (a dependency of orca-env): "
            "pip install -c requirements/constraints.txt scikit-image"
        ) from None
    return measure


def _number(label: str, key: str, value: Any, low: float, high: float, *, open_low: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{label}: {key} must be a finite number, got {value!r}")
    if (value <= low if open_low else value < low) or value > high:
        sign = ">" if open_low else ">="
        raise ValueError(f"{label}: {key} must be {sign} {low:g} and <= {high:g}, got {value!r}")
    return float(value)


def read_ros_map(path: str | os.PathLike[str]) -> OccupancyGrid:
    """A ROS ``map_server`` map: its YAML file and the image it names (relative to the YAML).

    As ``map_server`` reads it: ``x`` is a pixel's mean over its colour channels (an alpha
    channel is ignored), ``p = (255 - x) / 255`` (``p = x / 255`` with ``negate``); a cell is
    occupied where ``p > occupied_thresh``, free where ``p < free_thresh``, unknown otherwise.
    The top image row is the map's largest y; ``origin = [x, y, yaw]`` places the lower-left
    corner of the bottom-left pixel (yaw must be 0).

    Raises:
        ValueError: naming the file and the field: a missing or invalid field, an image that
            cannot be read as a grid of 8-bit grey or colour pixels.
        FileNotFoundError: a missing YAML or image file.
    """
    import yaml  # type: ignore[import-untyped]

    yaml_path = Path(path)
    label = str(yaml_path)
    try:
        text = yaml_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(f"map file {label!r} does not exist") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{label}: not a text YAML file: {exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"{label}: invalid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{label}: must be a YAML mapping of the map_server fields")
    for key in ROS_FIELDS:
        if key not in data:
            raise ValueError(
                f"{label}: {key} is required (a ROS map_server YAML has {', '.join(ROS_FIELDS)})"
            )
    image = data["image"]
    if not isinstance(image, str) or not image:
        raise ValueError(f"{label}: image must be a file name, got {image!r}")
    resolution = _number(label, "resolution", data["resolution"], 0.0, 1e6, open_low=True)
    origin = data["origin"]
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)
        or not all(math.isfinite(v) for v in origin)
    ):
        raise ValueError(f"{label}: origin must be [x, y, yaw] (3 finite numbers), got {origin!r}")
    if origin[2] != 0:
        raise ValueError(
            f"{label}: origin yaw must be 0 (rotated maps are not read), got {origin[2]!r}"
        )
    occupied = _number(label, "occupied_thresh", data["occupied_thresh"], 0.0, 1.0, open_low=False)
    free = _number(label, "free_thresh", data["free_thresh"], 0.0, 1.0, open_low=False)
    if free > occupied:
        raise ValueError(
            f"{label}: free_thresh ({free:g}) must not exceed occupied_thresh ({occupied:g})"
        )
    negate = data["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise ValueError(f"{label}: negate must be 0 or 1, got {negate!r}")
    mode = data.get("mode", "trinary")
    if mode not in ROS_MODES:
        raise ValueError(
            f"{label}: mode must be one of {', '.join(ROS_MODES)} (raw is not read), got {mode!r}"
        )
    image_path = yaml_path.parent / image
    grey = read_grey_image(image_path)
    p = grey / 255.0 if negate else (255.0 - grey) / 255.0
    cells = np.full(grey.shape, UNKNOWN, dtype=np.int8)
    cells[p > occupied] = OCCUPIED
    cells[p < free] = FREE
    cells.setflags(write=False)
    return OccupancyGrid(cells, resolution, (float(origin[0]), float(origin[1])), str(image_path))


def read_grey_image(path: str | os.PathLike[str]) -> NDArray[np.float64]:
    """(H, W) float64 in [0, 255]: an 8-bit grey or colour image (PNG, PGM, ...), each pixel the
    mean of its colour channels, alpha ignored. ValueError naming the file when it is not one."""
    from PIL import Image, UnidentifiedImageError

    label = str(path)
    if not Path(path).is_file():
        raise FileNotFoundError(f"map image {label!r} does not exist")
    try:
        with Image.open(path) as opened:
            frames = getattr(opened, "n_frames", 1)
            if frames != 1:
                raise ValueError(f"{label}: an image with {frames} frames is not a grid")
            img: Image.Image = opened
            if img.mode in ("1", "P"):
                img = img.convert("RGBA" if img.mode == "P" else "L")
            if img.mode not in ("L", "LA", "RGB", "RGBA"):
                raise ValueError(
                    f"{label}: image mode {img.mode} is not an 8-bit grey or colour grid"
                )
            pixels = np.asarray(img, dtype=np.float64)
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ValueError(f"{label}: not an image that can be read as a grid: {exc}") from None
    if pixels.ndim == 3:
        colour = 1 if pixels.shape[2] in (1, 2) else 3
        pixels = pixels[:, :, :colour].mean(axis=2)
    _check_size(label, pixels.shape)
    return pixels


def read_movingai_map(
    path: str | os.PathLike[str], resolution: float, origin: tuple[float, float] = (0.0, 0.0)
) -> OccupancyGrid:
    """A Moving AI ``.map`` file: ``type``, ``height``, ``width``, ``map`` and the rows.

    ``.``, ``G`` and ``S`` are free (:data:`MOVINGAI_FREE`), ``@``, ``O``, ``T`` and ``W``
    occupied (:data:`MOVINGAI_BLOCKED`); the first row is the map's largest y. The format has
    no scale: ``resolution`` (m per cell) and ``origin`` (m, the lower-left corner) place it.

    Raises:
        ValueError: naming the file and the line: a missing header, a row of the wrong length,
            an unknown terrain character.
    """
    label = str(path)
    try:
        lines = Path(path).read_text(encoding="ascii").splitlines()
    except FileNotFoundError:
        raise FileNotFoundError(f"map file {label!r} does not exist") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{label}: not a Moving AI map (ASCII text): {exc}") from None
    header: dict[str, str] = {}
    row = 0
    for key in ("type", "height", "width", "map"):
        line = lines[row].split() if row < len(lines) else []
        if not line or line[0] != key or len(line) != (1 if key == "map" else 2):
            got = repr(lines[row]) if row < len(lines) else "the end of the file"
            want = "map" if key == "map" else f"{key} <value>"
            raise ValueError(f"{label}: line {row + 1} must be '{want}', got {got}")
        header[key] = line[-1]
        row += 1
    size = []
    for key in ("height", "width"):
        value = header[key]
        if not value.isdigit() or int(value) < 1:
            raise ValueError(f"{label}: {key} must be a positive integer, got {value!r}")
        size.append(int(value))
    height, width = size
    _check_size(label, (height, width))
    body = lines[row : row + height]
    if len(body) < height or any(len(r) == 0 for r in body):
        raise ValueError(f"{label}: the map has fewer than height = {height} rows")
    if any(line.strip() for line in lines[row + height :]):
        raise ValueError(f"{label}: the map has more than height = {height} rows")
    cells = np.empty((height, width), dtype=np.int8)
    for i, text in enumerate(body):
        if len(text) != width:
            raise ValueError(f"{label}: line {row + i + 1} has {len(text)} cells, width = {width}")
        for j, ch in enumerate(text):
            if ch not in MOVINGAI_FREE and ch not in MOVINGAI_BLOCKED:
                raise ValueError(
                    f"{label}: line {row + i + 1}, column {j + 1}: unknown terrain {ch!r} "
                    f"(free: {''.join(sorted(MOVINGAI_FREE))}, blocked: "
                    f"{''.join(sorted(MOVINGAI_BLOCKED))})"
                )
        codes = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
        free = np.isin(codes, np.frombuffer("".join(MOVINGAI_FREE).encode(), dtype=np.uint8))
        cells[i] = np.where(free, FREE, OCCUPIED)
    cells.setflags(write=False)
    return OccupancyGrid(cells, float(resolution), (float(origin[0]), float(origin[1])), label)


def _check_size(label: str, shape: tuple[int, ...]) -> None:
    if len(shape) != 2 or min(shape) < 1:
        raise ValueError(f"{label}: not a 2-D grid (shape {shape})")
    if shape[0] * shape[1] > _MAX_CELLS:
        raise ValueError(
            f"{label}: {shape[0]} x {shape[1]} cells, more than the {_MAX_CELLS:,} a map may have"
        )


def _pieces(blocked: NDArray[np.bool_]) -> list[tuple[int, int, NDArray[np.bool_]]]:
    """The blocked cells as hole-free 4-connected pieces: ``(row, col, mask)``, the mask's
    top-left cell at ``(row, col)`` of the grid. A piece that encloses free cells (4-connected:
    a free cell boxed in at a diagonal touch counts) is cut along the grid column through the
    median column of its enclosed cells, which opens every hole crossing that column in both
    halves and makes no new one; then each half is split into its components again."""
    stack: list[tuple[int, int, NDArray[np.bool_]]] = []

    def push(r0: int, c0: int, mask: NDArray[np.bool_]) -> None:
        labels, _ = ndimage.label(mask)
        for k, box in enumerate(ndimage.find_objects(labels), start=1):
            if box is not None:
                stack.append((r0 + box[0].start, c0 + box[1].start, labels[box] == k))

    push(0, 0, blocked)
    stack.reverse()
    done = []
    while stack:
        r0, c0, mask = stack.pop()
        holes = ndimage.binary_fill_holes(mask) & ~mask
        if not holes.any():
            done.append((r0, c0, mask))
            continue
        cols = np.sort(np.nonzero(holes)[1])
        cut = int(cols[cols.size // 2])
        before = len(stack)
        push(r0, c0 + cut, mask[:, cut:])
        push(r0, c0, mask[:, :cut])
        stack[before:] = stack[before:][::-1]
    return sorted(done, key=lambda piece: (piece[0], piece[1]))


def _outline(measure: Any, mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """The exact outline of a hole-free 4-connected mask, (K, 2) ``(row, col)`` corners of the
    cells (cell (i, j) spans rows i - 0.5 to i + 0.5), without repeated or collinear points."""
    padded = np.pad(mask.astype(np.float64), 1)
    contours = measure.find_contours(padded, 0.5, fully_connected="low")
    if len(contours) != 1:  # pragma: no cover - a hole-free 4-connected piece has one outline
        raise RuntimeError(f"expected one outline of a hole-free piece, got {len(contours)}")
    trace = contours[0][:-1] - 1.0
    half_row = (trace[:, 0] % 1.0) == 0.5
    points = []
    for k in range(trace.shape[0]):
        a, b = trace[k], trace[(k + 1) % trace.shape[0]]
        points.append(a)
        if a[0] != b[0] and a[1] != b[1]:  # a diagonal step: put the cells' corner back
            corner = (a[0], b[1]) if half_row[k] else (b[0], a[1])
            points.append(np.array(corner))
    ring = np.array(points)
    prev, nxt = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
    cross = (ring[:, 0] - prev[:, 0]) * (nxt[:, 1] - ring[:, 1]) - (ring[:, 1] - prev[:, 1]) * (
        nxt[:, 0] - ring[:, 0]
    )
    return ring[cross != 0.0]


def grid_polygons(blocked: NDArray[np.bool_], tolerance: float = 0.0) -> list[NDArray[np.float64]]:
    """The blocked cells of a grid as counter-clockwise polygons, in cells.

    Args:
        blocked: (H, W) bool, row 0 the top row.
        tolerance: cells, the most the simplified outline may stray from the cells' exact
            outline (0: the exact outline; Douglas-Peucker, scikit-image's
            ``approximate_polygon``). A simplification that would make a polygon touch itself
            is redone at half the tolerance, down to the exact outline.

    Returns:
        (K, 2) arrays ``(x, y)`` in cells: x from the grid's left edge, y from its bottom edge
        (cell (i, j) spans x in [j, j + 1], y in [H - 1 - i, H - i]), ordered by the top-left
        corner of their bounding boxes.
    """
    measure = _require_skimage()
    mask = np.asarray(blocked, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"blocked must be a 2-D grid, got shape {mask.shape}")
    if not tolerance >= 0.0:
        raise ValueError(f"tolerance must be >= 0 cells, got {tolerance!r}")
    height = mask.shape[0]
    out = []
    for r0, c0, piece in _pieces(mask):
        exact = _outline(measure, piece) + np.array([r0, c0])
        xy = np.column_stack([exact[:, 1] + 0.5, height - 0.5 - exact[:, 0]])
        if _twice_area(xy) < 0.0:
            xy = xy[::-1]
        out.append(_simplified(measure, xy, tolerance))
    return out


def _twice_area(xy: NDArray[np.float64]) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _simplified(measure: Any, xy: NDArray[np.float64], tolerance: float) -> NDArray[np.float64]:
    """``xy`` (a closed counter-clockwise ring, K, 2) simplified within ``tolerance`` and still
    a valid polygon; the exact ring when every tolerance down to 1/64 of it fails."""
    step = tolerance
    while step >= tolerance / 64.0 and step > 0.0:
        closed = np.vstack([xy, xy[:1]])
        ring = measure.approximate_polygon(closed, step)[:-1]
        if ring.shape[0] >= 3 and _twice_area(ring) > 0.0:
            try:
                return np.array(validate_polygon(ring))
            except ValueError:
                pass
        step /= 2.0
    return xy


def grid_obstacles(
    grid: OccupancyGrid, tolerance: float, unknown: str = "blocked", name: str = "map"
) -> tuple[NDArray[np.float64], ...]:
    """The blocked cells of ``grid`` as validated counter-clockwise polygons in metres.

    ``tolerance`` (m) is the Douglas-Peucker tolerance (:func:`grid_polygons`); ``name`` leads
    the message of a polygon that fails validation.
    """
    res = grid.resolution
    x0, y0 = grid.origin
    polygons = grid_polygons(grid.blocked(unknown), tolerance / res)
    return tuple(
        validate_polygon(np.column_stack([x0 + p[:, 0] * res, y0 + p[:, 1] * res]), f"{name}[{k}]")
        for k, p in enumerate(polygons)
    )


def free_region(grid: OccupancyGrid, radius: float, unknown: str = "blocked") -> FreeRegion:
    """The largest 8-connected set of free cells where a robot of ``radius`` (m) fits.

    A cell fits when its centre is at least ``radius + resolution / 2`` from the centre of
    every blocked cell and of every cell outside the map (so the disc clears the blocked
    cells' edges along the axes); of several largest sets, the one with the first cell in
    row order. Starts and goals drawn there can reach each other, up to the width of the
    passages between them.
    """
    free = ~grid.blocked(unknown)
    clearance = ndimage.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1] * grid.resolution
    fits = free & (clearance - grid.resolution / 2.0 >= radius)
    labels, count = ndimage.label(fits, structure=np.ones((3, 3), dtype=bool))
    if count == 0:
        return FreeRegion(np.zeros((0, 2)), grid.resolution)
    sizes = np.bincount(labels.ravel())[1:]
    rows, cols = np.nonzero(labels == int(np.argmax(sizes)) + 1)
    height = grid.cells.shape[0]
    x0, y0 = grid.origin
    centers = np.column_stack(
        [x0 + (cols + 0.5) * grid.resolution, y0 + (height - 0.5 - rows) * grid.resolution]
    )
    centers.setflags(write=False)
    return FreeRegion(centers, grid.resolution)


_MAP_CACHE: dict[tuple[str, float | None, tuple[float, float]], tuple[tuple, OccupancyGrid]] = {}
"""Recently read maps by (path, resolution, origin), with the size and modification time of
their files (the YAML and its image) when read."""
_MAP_CACHE_SIZE = 8


def _stamp(path: Path) -> tuple[int, int] | None:
    try:
        stat = path.stat()
    except OSError:
        return None
    return stat.st_size, stat.st_mtime_ns


def load_map(
    path: str | os.PathLike[str],
    resolution: float | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
) -> OccupancyGrid:
    """The map at ``path``: a ``.map`` file (Moving AI; needs ``resolution``, m per cell, and
    takes ``origin``, m) or a ROS ``map_server`` YAML (any other name). A map read before is
    served again while its files (the YAML and its image) keep their size and modification
    time."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"map file {str(p)!r} does not exist")
    movingai = p.suffix == ".map"
    if movingai and resolution is None:
        raise ValueError(f"{p}: a Moving AI map needs a resolution (m per cell)")
    key = (str(p.resolve()), resolution if movingai else None, origin if movingai else (0.0, 0.0))
    hit = _MAP_CACHE.get(key)
    if hit is not None and all(_stamp(f) == stamp for f, stamp in hit[0]):
        return hit[1]
    if movingai:
        assert resolution is not None
        grid = read_movingai_map(p, resolution, origin)
    else:
        grid = read_ros_map(p)
    files = (p,) if movingai else (p, Path(grid.source))
    while len(_MAP_CACHE) >= _MAP_CACHE_SIZE:
        del _MAP_CACHE[next(iter(_MAP_CACHE))]
    _MAP_CACHE[key] = (tuple((f, _stamp(f)) for f in files), grid)
    return grid


@functools.lru_cache(maxsize=8)
def _cached_obstacles(
    grid: OccupancyGrid, tolerance: float, unknown: str, name: str
) -> tuple[NDArray[np.float64], ...]:
    return grid_obstacles(grid, tolerance, unknown, name)


def load_map_obstacles(
    grid: OccupancyGrid, tolerance: float, unknown: str = "blocked", name: str = "map"
) -> tuple[NDArray[np.float64], ...]:
    """:func:`grid_obstacles`, cached for the grids :func:`load_map` serves from its cache."""
    return _cached_obstacles(grid, tolerance, unknown, name)
