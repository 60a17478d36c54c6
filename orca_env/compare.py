"""Paired comparison of policies on the same episodes (``orca-env compare``).

Every policy of a scene meets the same episodes (seeds, obstacles, and the noise draws where
the policy does not change them), so the comparison uses the pairing: for each policy against
a reference policy, on the episodes both ran,

* the collision rates (overlaps deeper than 1 mm, any contact, any contact with a dynamic
  obstacle), success and safe success (success without an overlap deeper than 1 mm): the
  paired difference (policy - reference) with Newcombe's hybrid score 95 % interval and the
  exact McNemar p-value on the discordant episodes (only one of the two collided), with the Holm
  adjustment over the policies compared to the same reference;
* the episode's mean completion time, over the episodes *both* completed (every robot in
  time): the mean paired difference with a seeded BCa bootstrap 95 % interval and the
  Wilcoxon signed-rank p-value; the same for the number of contact events an episode (JSON
  only, ``contact_events``: where every episode has a contact, e.g. ``blocks``, the counts still
  differ).

The statistics are :mod:`orca_env.stats`; what each means and when to use which:
docs/benchmark.md ("Comparing policies").
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from orca_env.bench import run_bench
from orca_env.env.metrics import safe_success
from orca_env.stats import holm, paired_mean_difference, paired_proportions

OUTCOMES: dict[str, Callable[[Mapping[str, Any]], bool]] = {
    "collision_1mm": lambda record: bool(record["collided_1mm"]),
    "collision": lambda record: bool(record["collided"]),
    "dynamic_collision": lambda record: record["collisions"]["dynamic"] > 0,
    "success": lambda record: bool(record["success"]),
    "safe_success": safe_success,
}
"""The paired proportions of a comparison: its key -> the episode outcome it pairs (overlaps
deeper than 1 mm, any contact, any contact with a dynamic obstacle, success, success without
an overlap deeper than 1 mm)."""

BOOTSTRAP_SEED = 0
"""Default seed of the completion-time bootstrap (the figures are the same for the same seed)."""


def compare(
    scene: str,
    policies: Sequence[str],
    episodes: int,
    seed: int = 0,
    reference: str | None = None,
    workers: int = 1,
    options: dict[str, Any] | None = None,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
    bootstrap_seed: int = BOOTSTRAP_SEED,
) -> dict[str, Any]:
    """Run ``policies`` on the same ``episodes`` episodes of ``scene`` (bench seed ``seed``)
    and compare each with ``reference`` (default: the first policy); see
    :func:`compare_cells` for the result. The other arguments are :func:`orca_env.bench.bench`'s.

    Raises:
        ValueError: fewer than two policies, a ``reference`` not among them, or what
            :func:`orca_env.bench.bench` refuses, before any episode runs.
    """
    check_policies(policies, reference)
    result = run_bench(
        [scene], policies, episodes, seed, workers, options, progress, backend, address
    )
    return compare_cells(
        result.cells, scene, policies, reference, bootstrap_seed, seed=seed, options=options
    )


def compare_records(
    document: Mapping[str, Any],
    scene: str,
    policies: Sequence[str] | None = None,
    reference: str | None = None,
    bootstrap_seed: int = BOOTSTRAP_SEED,
) -> dict[str, Any]:
    """:func:`compare`'s result from a records document (:func:`orca_env.records.read_records`)
    instead of new runs: the cells of ``scene`` for ``policies`` (default: every policy of the
    scene, in the file's order).

    Raises:
        ValueError: ``scene`` or a policy has no cell in the document (the message lists what
            it has), fewer than two policies, or a ``reference`` not among them.
    """
    mine = [c for c in document["cells"] if c["scene"] == scene]
    if not mine:
        scenes = sorted({c["scene"] for c in document["cells"]})
        raise ValueError(f"scene {scene!r} has no records here; the file has {scenes}")
    present = [c["policy"] for c in mine]
    policies = list(present if policies is None else policies)
    missing = [p for p in policies if p not in present]
    if missing:
        raise ValueError(
            f"policy {missing[0]!r} has no records for {scene!r}; the file has {present}"
        )
    check_policies(policies, reference)
    return compare_cells(
        mine,
        scene,
        policies,
        reference,
        bootstrap_seed,
        seed=document["seed"],
        options=document["options"],
    )


def check_policies(policies: Sequence[str], reference: str | None) -> None:
    """ValueError on fewer than two policies, a policy named twice, or a ``reference`` not
    among them."""
    if len(policies) < 2:
        raise ValueError(f"compare needs at least two policies, got {list(policies)}")
    if len(set(policies)) != len(policies):
        raise ValueError(f"policies are named twice: {list(policies)}")
    if reference is not None and reference not in policies:
        raise ValueError(f"the reference {reference!r} is not among the policies {policies}")


def compare_cells(
    cells: Sequence[Mapping[str, Any]],
    scene: str,
    policies: Sequence[str],
    reference: str | None = None,
    bootstrap_seed: int = BOOTSTRAP_SEED,
    seed: int | None = None,
    options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Each of ``policies`` against ``reference`` (default the first) from their cells (each
    ``scene``, ``policy``, ``fair``, ``episodes``: records in episode order).

    Returns a dict: ``scene``, ``seed``, ``options``, ``episodes`` (pairs), ``reference``,
    ``policies`` (per policy: ``policy``, ``fair`` and its rates and mean completion time over
    the records), ``comparisons`` (per policy but the reference: ``policy``, ``reference`` and
    for each of :data:`OUTCOMES` a :func:`orca_env.stats.paired_proportions` dict (``a`` the
    policy, ``b`` the reference) plus ``mcnemar_p_holm``, ``contact_events`` a
    :func:`orca_env.stats.paired_mean_difference` dict of the episodes' contact events (every
    kind, robot-robot once per pair) over every episode, and ``completion_time`` one of the
    episodes' mean completion times over the episodes both succeeded).

    Raises:
        ValueError: a policy without its cell, or cells whose episode seeds differ.
    """
    by_policy = {c["policy"]: c for c in cells if c["scene"] == scene}
    for policy in policies:
        if policy not in by_policy:
            raise ValueError(f"no episodes of {policy!r} in {scene!r}")
    reference = policies[0] if reference is None else reference
    base = by_policy[reference]["episodes"]
    base_seeds = [r["seed"] for r in base]
    summaries, comparisons = [], []
    for policy in policies:
        records = by_policy[policy]["episodes"]
        if [r["seed"] for r in records] != base_seeds:
            raise ValueError(
                f"{scene}: {policy!r} and {reference!r} did not run the same episodes "
                "(their seeds differ): they cannot be paired"
            )
        summaries.append(_summary(policy, by_policy[policy]["fair"], records))
        if policy == reference:
            continue
        entry: dict[str, Any] = {"policy": policy, "reference": reference}
        for key, outcome in OUTCOMES.items():
            entry[key] = paired_proportions(
                [outcome(r) for r in records], [outcome(r) for r in base]
            )
        entry["contact_events"] = paired_mean_difference(
            [_events(r) for r in records], [_events(q) for q in base], seed=bootstrap_seed
        )
        both = [r["success"] and q["success"] for r, q in zip(records, base, strict=True)]
        entry["completion_time"] = paired_mean_difference(
            [r["completion_time"] if ok else None for r, ok in zip(records, both, strict=True)],
            [q["completion_time"] if ok else None for q, ok in zip(base, both, strict=True)],
            seed=bootstrap_seed,
        )
        comparisons.append(entry)
    for key in OUTCOMES:
        adjusted = holm([c[key]["mcnemar_p"] for c in comparisons])
        for entry, p in zip(comparisons, adjusted, strict=True):
            entry[key]["mcnemar_p_holm"] = p
    return {
        "scene": scene,
        "seed": seed,
        "options": dict(options or {}),
        "episodes": len(base),
        "reference": reference,
        "policies": summaries,
        "comparisons": comparisons,
    }


def _events(record: Mapping[str, Any]) -> float:
    """The episode's contact events of every kind (robot-robot once per pair)."""
    return float(sum(record["collisions"].values()))


SUMMARY_RATES: dict[str, str] = {
    "collision_rate": "collision",
    "collision_rate_1mm": "collision_1mm",
    "dynamic_collision_rate": "dynamic_collision",
    "success_rate": "success",
    "safe_success_rate": "safe_success",
}
"""A policy's rates in a comparison: its key -> the outcome of :data:`OUTCOMES` it counts."""


def _summary(policy: str, fair: bool, records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    n = len(records)
    times = [r["completion_time"] for r in records if r["completion_time"] is not None]
    rates = {
        key: sum(OUTCOMES[outcome](r) for r in records) / n
        for key, outcome in SUMMARY_RATES.items()
    }
    return {
        "policy": policy,
        "fair": bool(fair),
        **rates,
        "mean_completion_time": sum(times) / len(times) if times else None,
    }


def format_p(value: float | None) -> str:
    """A p-value as the tables print it: four decimals, ``< 0.0001`` below that, ``-`` for
    none."""
    if value is None:
        return "-"
    return "< 0.0001" if value < 1e-4 else f"{value:.4f}"


def _proportion(d: Mapping[str, Any]) -> str:
    low, high = d["ci95"]
    return (
        f"{100 * d['difference']:+.1f} [{100 * low:+.1f}, {100 * high:+.1f}] "
        f"({d['only_a']} / {d['only_b']}, p {format_p(d['mcnemar_p'])})"
    )


def format_comparison(result: Mapping[str, Any]) -> str:
    """A markdown table of one :func:`compare_cells` result: a line per policy, its rates, and
    against the reference the paired differences in percentage points with their 95 %
    intervals, the discordant episodes (only the policy / only the reference) and the exact
    McNemar p-value (overlaps deeper than 1 mm, any contact, contact with a dynamic obstacle,
    success, safe success), and the completion-time difference (s) over episodes both completed."""
    ref = result["reference"]
    lines = [
        f"{result['scene']}: {result['episodes']} paired episodes (bench seed "
        f"{result['seed']}), each policy against `{ref}`; differences in percentage points, "
        "policy - reference [95 % CI] (episodes only the policy / only the reference had, "
        "exact McNemar p); completion: the episode's mean completion time, over episodes "
        "both completed, mean difference (s) [95 % bootstrap CI] (pairs, Wilcoxon p).",
        "",
        "| policy | > 1 mm | any contact | dynamic | success | safe success | > 1 mm vs ref "
        "| any contact vs ref | dynamic vs ref | success vs ref | safe success vs ref "
        "| completion vs ref (s) | Holm p (> 1 mm) |",
        "|---|---:|---:|---:|---:|---:|---|---|---|---|---|---|---:|",
    ]
    against = {c["policy"]: c for c in result["comparisons"]}
    for s in result["policies"]:
        name = f"`{s['policy']}`" + ("" if s["fair"] else " *")
        cells = [
            name,
            f"{s['collision_rate_1mm']:.3f}",
            f"{s['collision_rate']:.3f}",
            f"{s['dynamic_collision_rate']:.3f}",
            f"{s['success_rate']:.3f}",
            f"{s['safe_success_rate']:.3f}",
        ]
        c = against.get(s["policy"])
        if c is None:
            cells += ["(reference)", "", "", "", "", "", ""]
        else:
            t = c["completion_time"]
            if t["difference"] is None:
                time = f"- ({t['n']} pairs)"
            else:
                ci = t["ci95"]
                interval = "" if ci is None else f" [{ci[0]:+.2f}, {ci[1]:+.2f}]"
                p_time = format_p(t["wilcoxon_p"])
                time = f"{t['difference']:+.2f}{interval} ({t['n']}, p {p_time})"
            cells += [
                _proportion(c["collision_1mm"]),
                _proportion(c["collision"]),
                _proportion(c["dynamic_collision"]),
                _proportion(c["success"]),
                _proportion(c["safe_success"]),
                time,
                format_p(c["collision_1mm"]["mcnemar_p_holm"]),
            ]
        lines.append("| " + " | ".join(cells) + " |")
    if any(not s["fair"] for s in result["policies"]):
        lines.append("\n\\* reads the true state: an upper bound, not a fair entry.")
    return "\n".join(lines)
