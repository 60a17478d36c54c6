"""Per-episode records of a bench: what each episode of each scene x policy cell gave.

A bench row aggregates its episodes; a record keeps one episode's outcome, so that two policies
of a cell can be compared on the same episodes (:mod:`orca_env.compare`). Every policy of a
bench meets the same episodes (episode k of bench seed S has seed ``episode_seed(S, k)``), so
record k of one cell and record k of another are a pair.

The records file (``orca-env bench --episodes-json PATH``) is strict JSON::

    {"format": "orca-env episodes", "version": 1, "orca_env": "0.3.0",
     "seed": 2, "episodes": 200, "options": {...},
     "cells": [{"scene": "scene3", "policy": "orca", "fair": true,
                "episodes": [{"episode": 0, "seed": ..., "collided": ..., ...}, ...]}, ...]}

one record a line, the same bytes whatever the workers or the backend (as the rows). The keys
of a record are :data:`RECORD_FIELDS` (docs/benchmark.md).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from orca_env.env.metrics import safe_success
from orca_env.world.collisions import CONTACT_KINDS

RECORDS_FORMAT = "orca-env episodes"
"""The ``format`` field of a records file."""
SUBMISSION_FORMAT = "orca-env submission"
"""The ``format`` field of a submission (:mod:`orca_env.submission`), which holds records too."""
RECORDS_VERSION = 2
"""The ``version`` field of a records file this code writes; it reads 1 too (records without
``safe_success``, which :func:`read_records` derives from ``success`` and ``collided_1mm``)."""
READABLE_VERSIONS = (1, RECORDS_VERSION)
"""The ``version`` fields of records files this code reads."""

RECORD_FIELDS: dict[str, str] = {
    "episode": "the episode's index k in the bench (0 .. episodes - 1)",
    "seed": "the episode's seed, episode_seed(bench seed, k)",
    "collided": "any contact event (an overlap deeper than 1 um)",
    "collided_1mm": "an overlap deeper than 1 mm",
    "collisions": "contact events by kind (robot / static / dynamic; robot-robot once per pair)",
    "collisions_1mm": "events of overlaps deeper than 1 mm, by kind",
    "max_penetration": "m, the episode's deepest overlap of any kind (0.0 if none)",
    "success": "every robot completed its task in time (contacts or not)",
    "safe_success": "success without an overlap deeper than 1 mm",
    "completion_time": "s, the mean completion time of the robots that completed; null if none",
    "makespan": "s, when the last robot completed; null unless every robot completed",
    "stuck": "robots that did not complete their task",
    "min_clearance": "m, the smallest gap between a robot and anything; null if nothing is near",
}
"""The keys of a per-episode record, in order, with their meaning."""


def episode_record(index: int, metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The record (keys :data:`RECORD_FIELDS`) of episode ``index`` from its metrics (what
    ``orca_env.bench.run_episode`` returns: the env's episode metrics plus ``seed``)."""
    times = [t for t in metrics["completion_time"] if t is not None]
    clearance = float(metrics["min_clearance"])
    return {
        "episode": int(index),
        "seed": int(metrics["seed"]),
        "collided": bool(metrics["collided"]),
        "collided_1mm": bool(metrics["collided_1mm"]),
        "collisions": {k: int(metrics["collisions"][k]) for k in CONTACT_KINDS},
        "collisions_1mm": {k: int(metrics["collisions_1mm"][k]) for k in CONTACT_KINDS},
        "max_penetration": max(0.0, *(float(v) for v in metrics["max_penetration"].values())),
        "success": bool(metrics["success"]),
        "safe_success": safe_success(metrics),
        "completion_time": math.fsum(times) / len(times) if times else None,
        "makespan": max(times) if metrics["success"] and times else None,
        "stuck": int(metrics["stuck"]),
        "min_clearance": clearance if math.isfinite(clearance) else None,
    }


def records_document(
    cells: Sequence[Mapping[str, Any]],
    seed: int,
    episodes: int,
    options: Mapping[str, Any],
    version: str,
) -> dict[str, Any]:
    """The records file's content: ``cells`` (each ``scene``, ``policy``, ``fair`` and
    ``episodes``, a list of records) of a bench of ``episodes`` episodes a cell seeded
    ``seed``, with environment ``options``, made by orca-env ``version``."""
    return {
        "format": RECORDS_FORMAT,
        "version": RECORDS_VERSION,
        "orca_env": version,
        "seed": int(seed),
        "episodes": int(episodes),
        "options": dict(options),
        "cells": [dict(cell) for cell in cells],
    }


def records_to_json(document: Mapping[str, Any]) -> str:
    """Strict JSON text of a records document: the header keys one a line, then each cell
    with one record a line (compact, diff-friendly), newline-terminated."""
    head = {k: v for k, v in document.items() if k != "cells"}
    lines = ["{"]
    for key, value in head.items():
        lines.append(f"  {json.dumps(key)}: {dumps(value)},")
    lines.append('  "cells": [')
    cells = document["cells"]
    for c, cell in enumerate(cells):
        lines.append("    {")
        for key, value in cell.items():
            if key != "episodes":
                lines.append(f"      {json.dumps(key)}: {dumps(value)},")
        lines.append('      "episodes": [')
        records = cell["episodes"]
        for r, record in enumerate(records):
            lines.append("        " + dumps(record) + ("," if r + 1 < len(records) else ""))
        lines.append("      ]")
        lines.append("    }" + ("," if c + 1 < len(cells) else ""))
    lines.append("  ]")
    lines.append("}")
    return "\n".join(lines) + "\n"


def dumps(value: Any) -> str:
    """One value as strict compact JSON, as the files of this module write it."""
    return json.dumps(value, allow_nan=False, separators=(", ", ": "))


def read_records(path: str | Path) -> dict[str, Any]:
    """The records document in ``path``, checked.

    A submission (:mod:`orca_env.submission`) is read as the records it holds.

    Raises:
        ValueError: not JSON, not a records file (``format``), another ``version``, a cell or
            record without one of its fields, or cells of one scene whose episode seeds differ
            (they would not be pairs); the message names the file and the field.
        OSError: the file cannot be read.
    """
    text = Path(path).read_text()
    try:
        document = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not JSON ({err})") from None
    formats = (RECORDS_FORMAT, SUBMISSION_FORMAT)
    if not isinstance(document, dict) or document.get("format") not in formats:
        raise ValueError(
            f"{path}: not a records file of orca-env bench --episodes-json or --submission "
            f"(field 'format' must be {RECORDS_FORMAT!r} or {SUBMISSION_FORMAT!r})"
        )
    version_field = "version" if document["format"] == RECORDS_FORMAT else "records_version"
    version = document.get(version_field)
    if version not in READABLE_VERSIONS:
        raise ValueError(
            f"{path}: field {version_field!r} is {version!r}; this orca-env reads records of "
            f"versions {', '.join(map(str, READABLE_VERSIONS))}"
        )
    derived = ("safe_success",) if version == 1 else ()
    for key in ("seed", "episodes", "options", "cells"):
        if key not in document:
            raise ValueError(f"{path}: field {key!r} missing")
    seeds_of_scene: dict[str, list[int]] = {}
    for c, cell in enumerate(document["cells"]):
        for key in ("scene", "policy", "fair", "episodes"):
            if key not in cell:
                raise ValueError(f"{path}: cells[{c}]: field {key!r} missing")
        for r, record in enumerate(cell["episodes"]):
            missing = [k for k in RECORD_FIELDS if k not in record and k not in derived]
            if missing:
                raise ValueError(f"{path}: cells[{c}].episodes[{r}]: field {missing[0]!r} missing")
            if derived:
                record["safe_success"] = safe_success(record)
        seeds = [int(record["seed"]) for record in cell["episodes"]]
        first = seeds_of_scene.setdefault(cell["scene"], seeds)
        if seeds != first:
            raise ValueError(
                f"{path}: cells[{c}] ({cell['scene']}, {cell['policy']}): its episode seeds "
                "differ from another policy's of the same scene, so they are not pairs"
            )
    return document


def merge_records(paths: Sequence[str | Path]) -> dict[str, Any]:
    """The records documents of ``paths`` (each read by :func:`read_records`) as one: their
    cells in order, for comparing policies that ran in separate benches on the same episodes.

    Raises:
        ValueError: a file with another bench seed, episode count or options than the first,
            a scene x policy cell in two files, cells of one scene whose episode seeds
            differ (the message names the file), or no files.
    """
    return merge_documents([(str(p), read_records(p)) for p in paths])


def merge_documents(sources: Sequence[tuple[str, Mapping[str, Any]]]) -> dict[str, Any]:
    """:func:`merge_records` of documents already read: ``(path, document)`` pairs, the path
    for the messages.

    Raises:
        ValueError: as :func:`merge_records`, or no documents.
    """
    if not sources:
        raise ValueError("merge_records: no files")
    (first_path, first), *rest = sources
    merged = {**first, "cells": list(first["cells"])}
    seen = {(c["scene"], c["policy"]) for c in merged["cells"]}
    seeds = {c["scene"]: [r["seed"] for r in c["episodes"]] for c in merged["cells"]}
    for path, document in rest:
        for key in ("seed", "episodes", "options"):
            if document[key] != merged[key]:
                raise ValueError(
                    f"{path}: field {key!r} is {document[key]!r}, {first_path} has "
                    f"{merged[key]!r}: the episodes are not the same, so they are not pairs"
                )
        for cell in document["cells"]:
            pair = (cell["scene"], cell["policy"])
            if pair in seen:
                raise ValueError(f"{path}: {pair[0]} x {pair[1]} is in an earlier file too")
            mine = [r["seed"] for r in cell["episodes"]]
            if seeds.setdefault(cell["scene"], mine) != mine:
                raise ValueError(
                    f"{path}: {pair[0]} x {pair[1]}: its episode seeds differ from an earlier "
                    "file's, so they are not pairs"
                )
            seen.add(pair)
            merged["cells"].append(cell)
    return merged
