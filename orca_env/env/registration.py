"""Register every built-in scene in PettingZoo's and Gymnasium's registries.

Ids are ``orca_env/{scene}-v{version}``: ``pettingzoo.make("parallel", "orca_env/scene3-v1")``,
``pettingzoo.make("aec", ...)``, and the single-agent view with
``gymnasium.make("orca_env:orca_env/scene3-v1")`` (Gymnasium's ``module:id`` form imports
``orca_env`` first, which registers everything).
"""

from __future__ import annotations

import gymnasium
import pettingzoo

from orca_env.scenes import list_scenes, load_scene


def scene_ids() -> dict[str, str]:
    """Built-in scene name -> registered id."""
    return {name: f"orca_env/{name}-v{load_scene(name).version}" for name in list_scenes()}


def register_all() -> None:
    """Register every built-in scene (parallel, AEC and single-agent); safe to call again."""
    for name, env_id in scene_ids().items():
        if env_id not in pettingzoo.parallel_registry:
            pettingzoo.register(
                "parallel", env_id, "orca_env.env.parallel:parallel_env", kwargs={"scene": name}
            )
        if env_id not in pettingzoo.aec_registry:
            pettingzoo.register("aec", env_id, "orca_env.env.parallel:env", kwargs={"scene": name})
        if env_id not in gymnasium.registry:
            gymnasium.register(
                env_id,
                entry_point="orca_env.env.single_agent:SingleAgentOrcaEnv",
                kwargs={"scene": name},
            )
