"""The ``warehouse`` scene's map, generated: ``python -m orca_env.scenes.warehouse_map`` writes
``orca_env/scenes/data/maps/warehouse.png`` and ``warehouse.yaml`` (a ROS ``map_server`` map).

A 64 m x 40 m hall at 0.1 m per cell (640 x 400 cells): outer walls with ten truck bays in the
south wall; a docking area along it with two rows of pallets and a row of building columns;
and the storage area, three blocks of 18 double racks (1.0 m deep, 5.2 m long,
each four 1.15 m shelf units with 0.2 m gaps between their frames, narrower than a robot)
between 2.3 m aisles running north-south, with 2.4 m cross aisles between the blocks. Nothing is
downloaded: the numbers below are the map. ``tests/scenes/test_maps.py`` checks that the files in
the repository are what this module writes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

RESOLUTION = 0.1
"""m per cell."""
WIDTH, HEIGHT = 64.0, 40.0
"""m, the hall's outer size."""
WALL = 0.3
"""m, wall thickness."""
BAYS = 10
"""truck bays in the south wall."""
BAY_WIDTH, BAY_DEPTH = 3.0, 1.5
"""m; a bay is a 3.0 m wide recess 1.5 m deep behind the south wall."""
DOCK_WALL_Y = 1.8
"""m, the inner face of the south wall (the bays reach south of it, to the map's edge)."""
RACK_DEPTH, RACK_LENGTH = 1.0, 5.2
"""m, a double rack's size (x, y)."""
RACK_UNITS, UNIT_GAP = 4, 0.2
"""shelf units per rack and the gap between their frames, m."""
AISLE = 2.3
"""m, between neighbouring racks."""
RACKS_PER_ROW, RACK_ROWS = 18, 3
CROSS_AISLE = 2.4
"""m, between the blocks of racks."""
STORAGE_Y0 = 12.0
"""m, the south end of the first block of racks."""
PILLAR = 0.4
"""m, side of a building column."""
MAP_NAME = "warehouse"
OUT_DIR = Path(__file__).parent / "data" / "maps"


def _fill(grid: NDArray[np.bool_], x0: float, y0: float, x1: float, y1: float) -> None:
    """Block the cells whose centres lie in ``[x0, x1] x [y0, y1]`` (m; row 0 at the top)."""
    h, w = grid.shape
    cols = (np.arange(w) + 0.5) * RESOLUTION
    ys = (h - 0.5 - np.arange(h)) * RESOLUTION
    rows = (ys >= y0) & (ys <= y1)
    grid[np.ix_(rows, (cols >= x0) & (cols <= x1))] = True


def rack_origins() -> list[tuple[float, float]]:
    """(x, y) m of the south-west corner of every rack, row by row."""
    span = RACKS_PER_ROW * RACK_DEPTH + (RACKS_PER_ROW - 1) * AISLE
    x_start = (WIDTH - span) / 2.0
    return [
        (x_start + k * (RACK_DEPTH + AISLE), STORAGE_Y0 + r * (RACK_LENGTH + CROSS_AISLE))
        for r in range(RACK_ROWS)
        for k in range(RACKS_PER_ROW)
    ]


def warehouse_grid() -> NDArray[np.bool_]:
    """(400, 640) bool: the blocked cells, row 0 the north edge (the image's top row)."""
    grid = np.zeros((round(HEIGHT / RESOLUTION), round(WIDTH / RESOLUTION)), dtype=bool)
    # Outer walls: north, west, east, and the south wall with its truck bays.
    _fill(grid, 0.0, HEIGHT - WALL, WIDTH, HEIGHT)
    _fill(grid, 0.0, DOCK_WALL_Y - WALL, WALL, HEIGHT)
    _fill(grid, WIDTH - WALL, DOCK_WALL_Y - WALL, WIDTH, HEIGHT)
    pitch = (WIDTH - 2 * WALL) / BAYS
    bay_bottom = DOCK_WALL_Y - BAY_DEPTH
    edges = [WALL]
    for b in range(BAYS):
        left = WALL + b * pitch + (pitch - BAY_WIDTH) / 2.0
        edges += [left, left + BAY_WIDTH]
        # The bay: a recess of the south wall, with its own back and side walls.
        _fill(grid, left - WALL, bay_bottom - WALL, left + BAY_WIDTH + WALL, bay_bottom)
        _fill(grid, left - WALL, bay_bottom, left, DOCK_WALL_Y)
        _fill(grid, left + BAY_WIDTH, bay_bottom, left + BAY_WIDTH + WALL, DOCK_WALL_Y)
    edges.append(WIDTH - WALL)
    for left, right in zip(edges[0::2], edges[1::2], strict=True):
        _fill(grid, left - WALL, DOCK_WALL_Y - WALL, right + WALL, DOCK_WALL_Y)
    # Docking area: two rows of 1.2 m pallets in front of the bays, building columns along the
    # main aisle north of them.
    for b in range(BAYS):
        centre = WALL + (b + 0.5) * pitch
        for y in (4.2, 6.6):
            for dx in (-0.8, 0.8):
                _fill(grid, centre + dx - 0.6, y - 0.6, centre + dx + 0.6, y + 0.6)
    for k in range(11):
        x = 3.0 + k * 5.8
        _fill(grid, x - PILLAR / 2, 9.6 - PILLAR / 2, x + PILLAR / 2, 9.6 + PILLAR / 2)
    # Storage: double racks of shelf units with gaps between their frames.
    unit = (RACK_LENGTH - (RACK_UNITS - 1) * UNIT_GAP) / RACK_UNITS
    for x, y in rack_origins():
        for u in range(RACK_UNITS):
            y0 = y + u * (unit + UNIT_GAP)
            _fill(grid, x, y0, x + RACK_DEPTH, y0 + unit)
    return grid


def yaml_text() -> str:
    """The map_server YAML of the map."""
    return (
        "# The warehouse scene's map, written by python -m orca_env.scenes.warehouse_map\n"
        f"image: {MAP_NAME}.png\n"
        f"resolution: {RESOLUTION}\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
        "mode: trinary\n"
    )


def write(out_dir: Path = OUT_DIR) -> tuple[Path, Path]:
    """Write ``warehouse.png`` (blocked black, free white, 8-bit grey) and ``warehouse.yaml``
    into ``out_dir``; returns their paths."""
    from PIL import Image

    out_dir.mkdir(parents=True, exist_ok=True)
    image = out_dir / f"{MAP_NAME}.png"
    pixels = np.where(warehouse_grid(), 0, 254).astype(np.uint8)
    Image.fromarray(pixels, mode="L").save(image, optimize=True)
    meta = out_dir / f"{MAP_NAME}.yaml"
    meta.write_text(yaml_text(), encoding="utf-8")
    return image, meta


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT_DIR, help="folder to write into")
    args = parser.parse_args(argv)
    for path in write(args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
