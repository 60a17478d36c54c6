"""A single-agent Gymnasium view: one learning robot among robots driven by ORCA.

The other robots are part of the environment here, like CrowdNav's simulated humans: they run
plain ORCA (share 0.5 against everyone, dynamic obstacles included) on the true state with the
scene's ORCA parameters and their task's preferred velocities. The learner sees only its own
observation; its episode ends when it completes its task or the scene's ``max_cycles`` runs out.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray

from orca_env.core.solver import solve
from orca_env.env.metrics import EPISODE_METRICS_KEY
from orca_env.env.parallel import OrcaParallelEnv, check_reset_options, check_seed
from orca_env.scenes import tasks
from orca_env.scenes.spec import Scene


def orca_on_true_state(env: OrcaParallelEnv) -> NDArray[np.float64]:
    """(N, 2) plain-ORCA commands for every robot from the true state, in one solver call.

    Dynamic obstacles enter as agents moving with their current velocity (they do not react).
    """
    world, scene = env.world, env.scene
    pref = tasks.preferred_velocities(
        scene.task, world.task_state, world.positions, world.max_speed, world.starts, world.goals
    )
    out = solve(world.orca_inputs(pref))
    return out[: scene.num_robots]


class SingleAgentOrcaEnv(gymnasium.Env):
    """Robot ``learner`` of a scene learns; the others run ORCA (see the module docstring).

    Spaces, rewards and the observation layout are those of :class:`OrcaParallelEnv` for that
    robot; ``info`` is its ``infos`` entry, with the episode metrics when the learner's episode
    ends (unless ``info_format="arrays"``). Arguments: ``scene``, ``learner`` (robot index, 0
    by default) and the options of :class:`OrcaParallelEnv`. The class-level ``metadata`` declares
    the render modes (for ``gymnasium.make(..., render_mode=...)``); an instance's also has the
    scene's name and frame rate.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (typed as gymnasium.Env types it)
        "render_modes": list(OrcaParallelEnv.metadata["render_modes"]),
        "render_fps": OrcaParallelEnv.metadata["render_fps"],
    }

    def __init__(self, scene: str | Scene = "scene3", learner: int = 0, **options: Any) -> None:
        self.parallel = OrcaParallelEnv(scene, **options)
        n = self.parallel.scene.num_robots
        if not isinstance(learner, (int, np.integer)) or not 0 <= learner < n:
            raise ValueError(f"learner must be a robot index in [0, {n}), got {learner!r}")
        self.learner = f"robot_{int(learner)}"
        self.observation_space = self.parallel.observation_space(self.learner)
        self.action_space = self.parallel.action_space(self.learner)
        self.render_mode = self.parallel.render_mode
        self.metadata = {
            **self.parallel.metadata,
            "render_modes": list(self.metadata["render_modes"]),
        }

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[NDArray[np.float32], dict]:
        """Start an episode; ``seed`` and ``options`` as for :meth:`OrcaParallelEnv.reset`."""
        seed = check_seed(seed)
        check_reset_options(options)
        super().reset(seed=seed)
        obs, infos = self.parallel.reset(seed=seed, options=options)
        return obs[self.learner], infos[self.learner]

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict]:
        """One step with the learner's (2,) command, m/s; errors as :meth:`OrcaParallelEnv.step`
        (RuntimeError before the first reset or after the episode ended)."""
        self.parallel.check_can_step()
        commands = orca_on_true_state(self.parallel)
        actions = {a: commands[self.parallel.agent_name_mapping[a]] for a in self.parallel.agents}
        actions[self.learner] = action
        obs, rewards, terms, truncs, infos = self.parallel.step(actions)
        info = infos[self.learner]
        terminated, truncated = terms[self.learner], truncs[self.learner]
        if (
            (terminated or truncated)
            and self.parallel.info_format != "arrays"
            and EPISODE_METRICS_KEY not in info
        ):
            info[EPISODE_METRICS_KEY] = self.parallel.episode_metrics()
        return obs[self.learner], rewards[self.learner], terminated, truncated, info

    def render(self) -> Any:  # Gymnasium types it as its own RenderFrame
        """The parallel env's frame: (H, W, 3) uint8 in ``rgb_array`` mode, else None."""
        return self.parallel.render()

    def close(self) -> None:
        self.parallel.close()
