"""Your own policy on the bench: by reference (module or file) or as an object, a class, a
factory or a plain function, with the same rows as a registered policy."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

import orca_env
from baselines.orca import OrcaPolicy
from baselines.registry import make_policy, parse_policy_spec
from baselines.rollout import run_episode
from orca_env.bench import bench, summarize
from orca_env.cli import main
from orca_env.env.metrics import row_values

ROOT = Path(__file__).resolve().parents[2]


class MyOrca(OrcaPolicy):
    """A user's subclass: the rows must be those of ``orca`` itself."""


def cautious(measurement, share=0.8):  # type: ignore[no-untyped-def]
    return share * np.asarray(measurement.pref_velocity)


def stop_all(observations):  # type: ignore[no-untyped-def]
    return {agent: np.zeros(2) for agent in observations}


def _without_labels(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "policy"} for r in rows]


def test_a_class_gives_the_rows_of_the_registered_policy() -> None:
    mine = orca_env.evaluate(MyOrca, scenes=["scene1", "scene3"], episodes=3, seed=2)
    reference = bench(["scene1", "scene3"], ["orca"], 3, seed=2, progress=False)
    assert [r["policy"] for r in mine] == ["MyOrca", "MyOrca"]
    assert _without_labels(mine) == _without_labels(reference)


def test_objects_factories_and_functions_run_and_label_their_rows() -> None:
    rows = orca_env.evaluate(
        [cautious, stop_all, MyOrca(), "orca:margin=0.05"], scenes=["scene1"], episodes=2
    )
    assert [r["policy"] for r in rows] == ["cautious", "stop_all", "MyOrca", "orca:margin=0.05"]
    assert rows[0]["success_rate"] == 1.0 and rows[1]["success_rate"] == 0.0
    assert all(r["fair"] for r in rows)
    named = orca_env.evaluate(lambda: MyOrca(), scenes=["scene1"], episodes=1, name="factory")
    assert named[0]["policy"] == "factory"
    twins = orca_env.evaluate([lambda m: cautious(m), lambda m: 0 * cautious(m)], ["scene1"], 1)
    assert [r["policy"] for r in twins] == ["lambda", "lambda_2"]
    assert twins[0]["success_rate"] == 1.0 and twins[1]["success_rate"] == 0.0


def test_forked_workers_run_objects_with_the_same_rows() -> None:
    one = orca_env.evaluate(cautious, scenes=["scene1"], episodes=4, seed=3)
    two = orca_env.evaluate(cautious, scenes=["scene1"], episodes=4, seed=3, workers=2)
    assert one == two


def test_references_to_a_file_and_a_module_with_options(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "my_policy.py").write_text(
        textwrap.dedent(
            """
            import numpy as np

            def cautious(measurement, share=0.8):
                return share * np.asarray(measurement.pref_velocity)
            """
        )
    )
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert parse_policy_spec("my_policy.py:cautious:share=0.5") == (
        "my_policy.py:cautious",
        {"share": 0.5},
    )
    specs = ["my_policy.py:cautious", "my_policy.py:cautious:share=0.5", "my_policy:cautious"]
    args = ["bench", "--scenes", "scene1", "--episodes", "2", "--no-progress", "--workers", "2"]
    assert main([*args, "--policies", *specs, "--json", "rows.json"]) == 0
    rows = orca_env.evaluate(specs, scenes=["scene1"], episodes=2)
    assert rows[0]["mean_completion_time"] < rows[1]["mean_completion_time"]  # slower at 0.5
    assert _without_labels([rows[0]]) == _without_labels([rows[2]])
    assert '"policy": "my_policy.py:cautious:share=0.5"' in (tmp_path / "rows.json").read_text()


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("nowhere.py:policy", "policy file 'nowhere.py': not found"),
        ("baselines.orca:Nothing", "baselines.orca has no 'Nothing'"),
        ("no_such_module_here:Policy", "no module 'no_such_module_here'"),
        ("baselines.orca:OrcaPolicy:speed=2", "has no option 'speed'"),
    ],
)
def test_bad_references_say_what_is_wrong(spec: str, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        make_policy(spec)


def test_what_cannot_be_a_policy_is_refused() -> None:
    with pytest.raises(TypeError, match="takes one argument"):
        orca_env.evaluate(lambda a, b: None, scenes=["scene1"], episodes=1)
    with pytest.raises(ValueError, match="is a registered policy's name"):
        orca_env.evaluate(cautious, scenes=["scene1"], episodes=1, name="orca")
    with pytest.raises(ValueError, match="the function has no option 'speed'"):
        make_policy("tests.baselines.test_user_policies:cautious:speed=1")


def test_run_episode_summarize_and_row_values_take_what_a_user_passes() -> None:
    env = orca_env.parallel_env("scene1")
    episodes = [run_episode(env, cautious, seed=s) for s in range(2)]
    row = summarize("scene1", "slow_greedy", episodes)
    assert row["policy"] == "slow_greedy" and row["fair"] is True
    assert row_values(episodes)["success_rate"] == row["success_rate"] == 1.0
    assert summarize("scene1", "orca_oracle", episodes)["fair"] is False


def test_the_documented_example_runs() -> None:
    text = (ROOT / "docs" / "benchmark.md").read_text()
    section = text[text.index("## Evaluate your own policy") :]
    (block,) = re.findall(r"```python\n(.*?)```", section[: section.index("\n## ", 3)], re.S)
    assert len(block.strip().splitlines()) <= 12
    namespace: dict = {}
    exec(compile(block, "docs/benchmark.md", "exec"), namespace)
    assert [r["scene"] for r in namespace["rows"]] == ["scene1", "scene3"]
