"""The solver's inputs prepared from several threads at once: the prepared-obstacle cache stays
consistent (it is shared by every thread of a process)."""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterator

import numpy as np
import pytest

from orca_env.core import orca_velocities, prepare_obstacles


@pytest.fixture
def fast_thread_switches() -> Iterator[None]:
    before = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as CPython allows
    yield
    sys.setswitchinterval(before)


def _square(x: float) -> list[np.ndarray]:
    return [np.array([[x, 0.0], [x + 0.5, 0.0], [x + 0.5, 0.5], [x, 0.5]])]


@pytest.mark.usefixtures("fast_thread_switches")
def test_threads_preparing_changing_obstacles_agree_with_one_thread() -> None:
    maps = [_square(x) for x in np.linspace(0.0, 5.0, 64)]  # more maps than the cache holds
    solve = dict(
        radius=0.2, max_speed=1.0, time_step=0.1, neighbor_dist=3.0, max_neighbors=5,
        time_horizon=2.0, time_horizon_obst=2.0,
    )  # fmt: skip
    positions = np.array([[-1.0, -1.0], [2.0, -1.0], [0.5, 2.0]])
    pref = np.array([[1.0, 1.0], [-1.0, 1.0], [0.0, -1.0]])

    def velocities(obstacles: object) -> np.ndarray:
        return orca_velocities(positions, np.zeros((3, 2)), pref, obstacles=obstacles, **solve)

    expected = [velocities(m) for m in maps]
    errors: list[BaseException] = []
    mismatches: list[int] = []

    def work(offset: int) -> None:
        try:
            for rounds in range(40):
                for k in range(len(maps)):
                    j = (7 * k + offset + rounds) % len(maps)
                    prepared = prepare_obstacles(maps[j])
                    if rounds % 10 == 0 and not np.array_equal(velocities(prepared), expected[j]):
                        mismatches.append(j)
        except BaseException as err:
            errors.append(err)

    threads = [threading.Thread(target=work, args=(5 * i,)) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == [] and mismatches == []
