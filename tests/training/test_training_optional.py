"""The environment and the baselines run without the [train] extra (torch, SB3)."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def test_environment_runs_without_torch_and_sb3() -> None:
    script = textwrap.dedent(
        """
        import sys

        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("torch", "stable_baselines3", "supersuit"):
                    raise ImportError(f"{name} is blocked")

        sys.meta_path.insert(0, Block())
        import orca_env
        from baselines import make_policy
        from baselines.rollout import run_episode

        env = orca_env.parallel_env("scene3", max_cycles=20)
        metrics = run_episode(env, make_policy("orca_kf"), seed=0)
        assert metrics["steps"] == 20
        try:
            make_policy("residual")
        except ImportError as err:
            assert "[train]" in str(err), err
        else:
            raise AssertionError("residual without torch did not fail")
        assert not any(m.split(".")[0] in ("torch", "stable_baselines3") for m in sys.modules)
        print("ok")
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"
