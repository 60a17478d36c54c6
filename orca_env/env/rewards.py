"""The reward of every robot in a step, from what the step did to it on the true state.

Per robot and step: ``REWARD_PROGRESS`` per metre of progress toward its current target (arc
length while orbiting), minus ``PENALTY_TIME``, minus ``PENALTY_COLLISION[kind]`` per contact
event, plus ``REWARD_DONE`` when it completes its task. Rewards are not observations: they are
computed from the true state, the :class:`StepOutcome` the env keeps as ``env.last_step``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from orca_env.core._jit import compiled_leaf
from orca_env.scenes import tasks
from orca_env.scenes.spec import TaskSpec
from orca_env.scenes.tasks import ORBIT, TaskState
from orca_env.world.batch import BatchStepResult
from orca_env.world.collisions import CONTACT_KINDS
from orca_env.world.world import StepResult

REWARD_PROGRESS = 1.0
"""Reward per metre of progress toward the current target (or of arc swept while orbiting)."""
REWARD_DONE = 10.0
"""Reward once, when the robot completes its task."""
PENALTY_COLLISION: dict[str, float] = dict.fromkeys(CONTACT_KINDS, 5.0)
"""Penalty per contact event (the start of a contact), by kind (``CONTACT_KINDS``)."""
PENALTY_TIME = 0.01
"""Penalty per step while the task is not done."""


class StepOutcome(NamedTuple):
    """What the last step did to every robot, from the true state (for reward shaping).

    Attributes:
        progress: (N,) m toward the current target (arc length while orbiting).
        contacts: kind (``CONTACT_KINDS``) -> (N,) contact events started.
        clearance: (N,) m, distance to the nearest thing after the step (negative: overlap).
        finished: (N,) bool, completed the task in this step.
    """

    progress: NDArray[np.float64]
    contacts: dict[str, NDArray[np.int64]]
    clearance: NDArray[np.float64]
    finished: NDArray[np.bool_]


def step_rewards(outcome: StepOutcome) -> NDArray[np.float64]:
    """(N,) reward of every robot for the step that had ``outcome`` (module docstring)."""
    reward = np.empty(outcome.progress.shape[0])
    _fill_rewards(
        outcome.progress,
        tuple(outcome.contacts[kind] for kind in PENALTY_COLLISION),
        tuple(map(float, PENALTY_COLLISION.values())),
        outcome.finished,
        REWARD_PROGRESS,
        PENALTY_TIME,
        REWARD_DONE,
        reward,
    )
    return reward


@compiled_leaf
def _fill_rewards(
    progress: np.ndarray,
    contacts: tuple[np.ndarray, ...],
    penalties: tuple[float, ...],
    finished: np.ndarray,
    reward_progress: float,
    penalty_time: float,
    reward_done: float,
    reward: np.ndarray,
) -> None:
    """Into ``reward`` (N,): the module docstring's sum, term by term in its order (progress
    and time, each kind's contact events times its penalty, completion): one pass with numpy's
    operations and order, so its values bit for bit."""
    for i in range(progress.shape[0]):
        r = reward_progress * progress[i] - penalty_time
        for k in range(len(contacts)):
            r -= penalties[k] * contacts[k][i]
        r += reward_done * (1.0 if finished[i] else 0.0)
        reward[i] = r


@compiled_leaf
def progress_and_travel(
    target: np.ndarray,
    before: np.ndarray,
    after: np.ndarray,
    phase_before: np.ndarray,
    phase_after: np.ndarray,
    swept_before: np.ndarray,
    swept_after: np.ndarray,
    orbit_ring: float,
    done: np.ndarray,
    finished: np.ndarray,
    progress: np.ndarray,
    moved: np.ndarray,
    on_task: np.ndarray,
) -> None:
    """Per robot, into ``progress``, ``moved``, ``on_task`` (N,): the distance to the (N, 2)
    ``target`` before minus after the step (m; the swept angle times ``orbit_ring`` where the
    robot orbited before and after), the distance moved (m), and whether it was on its task
    (not done, or finished in this step). Row norms as numpy forms them (x*x + y*y, then the
    square root), so the results are numpy's bit for bit."""
    for i in range(target.shape[0]):
        dx, dy = target[i, 0] - before[i, 0], target[i, 1] - before[i, 1]
        ex, ey = target[i, 0] - after[i, 0], target[i, 1] - after[i, 1]
        if phase_before[i] == ORBIT and phase_after[i] == ORBIT:
            progress[i] = (swept_after[i] - swept_before[i]) * orbit_ring
        else:
            progress[i] = math.sqrt(dx * dx + dy * dy) - math.sqrt(ex * ex + ey * ey)
        sx, sy = after[i, 0] - before[i, 0], after[i, 1] - before[i, 1]
        moved[i] = math.sqrt(sx * sx + sy * sy)
        on_task[i] = (not done[i]) or finished[i]


class TaskSnapshot(NamedTuple):
    """The true state a step's outcome is measured against, before the step: (R, 2) positions
    and targets, m, and (R,) task phases and swept angles (R robots: one world's, or the
    robots of several copies stacked)."""

    positions: NDArray[np.float64]
    target: NDArray[np.float64]
    phase: NDArray[np.int64]
    swept: NDArray[np.float64]


def task_snapshot(
    task: TaskSpec,
    state: TaskState,
    positions: NDArray[np.float64],
    starts: NDArray[np.float64],
    goals: NDArray[np.float64] | None,
) -> TaskSnapshot:
    """What the coming step's outcome is measured against, from the (R, 2) true positions."""
    target = tasks.targets(task, state, positions, starts, goals)
    return TaskSnapshot(positions, target, state.phase.copy(), state.swept.copy())


def step_outcome(
    before: TaskSnapshot,
    positions: NDArray[np.float64],
    state: TaskState,
    orbit_ring: float,
    result: StepResult | BatchStepResult,
) -> tuple[StepOutcome, NDArray[np.float64], NDArray[np.bool_]]:
    """What a step did to every robot, given the snapshot before it, the (R, 2) true positions
    and task state after it and the world's step result: its :class:`StepOutcome` (progress
    toward the target it had before, arc length while orbiting; contact events by kind;
    clearance; completion), and (R,) m each robot moved, (R,) whether it was on its task."""
    r = positions.shape[0]
    progress, moved, on_task = np.empty(r), np.empty(r), np.empty(r, dtype=bool)
    progress_and_travel(
        before.target,
        before.positions,
        positions,
        before.phase,
        state.phase,
        before.swept,
        state.swept,
        float(orbit_ring),
        state.done,
        result.finished,
        progress,
        moved,
        on_task,
    )
    contacts = {kind: result.contacts.events(kind) for kind in CONTACT_KINDS}
    return StepOutcome(progress, contacts, result.clearance, result.finished), moved, on_task
