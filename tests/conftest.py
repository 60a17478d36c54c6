"""Shared set-up of the test session.

``import orca_env`` calls no compiled kernel (docs/environment.md, import time), so the first
kernel call of a process also sets up numba's CPU target (about 0.5 s). A property test
(hypothesis, 200 ms deadline per example) that happened to make that first call would fail on
time alone. Loading every built-in scene here, once per session (what ``import orca_env``
did before it deferred the kernels), makes that call before any test runs.
"""

from __future__ import annotations

import orca_env

for _scene in orca_env.list_scenes():
    orca_env.load_scene(_scene)
