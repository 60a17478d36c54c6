"""The per-robot reward of a step (``orca_env.env.rewards``), from a hand-made outcome."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from orca_env.env import parallel, rewards
from orca_env.env.rewards import (
    PENALTY_COLLISION,
    PENALTY_TIME,
    REWARD_DONE,
    REWARD_PROGRESS,
    StepOutcome,
    step_rewards,
)
from orca_env.world.collisions import CONTACT_KINDS


def test_penalties_cover_every_contact_kind() -> None:
    assert tuple(PENALTY_COLLISION) == CONTACT_KINDS


def test_names_stay_importable_from_the_env() -> None:
    for name in ("REWARD_PROGRESS", "REWARD_DONE", "PENALTY_COLLISION", "PENALTY_TIME"):
        assert getattr(parallel, name) is getattr(rewards, name)
    assert parallel.StepOutcome is StepOutcome
    assert parallel.DANGER_DISTANCE == 0.1


def test_reward_terms() -> None:
    """Progress, time, one penalty per contact event by kind, and the completion bonus."""
    contacts = {kind: np.zeros(3, dtype=np.int64) for kind in CONTACT_KINDS}
    contacts["static"][1] = 1
    contacts["dynamic"][1] = 2
    outcome = StepOutcome(
        progress=np.array([0.05, 0.0, -0.02]),
        contacts=contacts,
        clearance=np.array([1.0, -0.01, 0.5]),
        finished=np.array([False, False, True]),
    )
    expected = [
        REWARD_PROGRESS * 0.05 - PENALTY_TIME,
        -PENALTY_TIME - PENALTY_COLLISION["static"] - 2 * PENALTY_COLLISION["dynamic"],
        REWARD_PROGRESS * -0.02 - PENALTY_TIME + REWARD_DONE,
    ]
    np.testing.assert_allclose(step_rewards(outcome), expected, rtol=0, atol=1e-12)


counts = st.lists(st.integers(0, 3), min_size=5, max_size=5).map(
    lambda c: np.array(c, dtype=np.int64)
)
finite = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(finite, min_size=5, max_size=5),
    st.tuples(counts, counts, counts),
    st.lists(st.booleans(), min_size=5, max_size=5),
)
def test_rewards_are_the_numpy_sum_bit_for_bit(
    progress: list[float], events: tuple, finished: list[bool]
) -> None:
    """The compiled pass gives the module docstring's sum as numpy forms it, term by term
    (zeros of either sign included)."""
    contacts = dict(zip(CONTACT_KINDS, events, strict=True))
    outcome = StepOutcome(
        progress=np.array(progress),
        contacts=contacts,
        clearance=np.zeros(5),
        finished=np.array(finished),
    )
    expected = REWARD_PROGRESS * outcome.progress - PENALTY_TIME
    for kind, penalty in PENALTY_COLLISION.items():
        expected -= penalty * contacts[kind]
    expected += REWARD_DONE * outcome.finished
    assert step_rewards(outcome).tobytes() == expected.tobytes()
