"""Leaderboard submissions: what ran, what it gave, and a rerun that checks it.

A submission (``orca-env bench ... --submission FILE``) is one strict-JSON file that holds

* what ran: the bench's scenes, policy specs, episode count, seed and environment options,
  the command line, and for every policy the files it depends on (a policy file, the module
  of a ``module:Name`` reference, a residual's ``.zip`` and ``.json``, an RLlib checkpoint
  folder) with their SHA-256;
* what it gave: the bench rows and every episode's record (the cells of
  :func:`orca_env.records.records_document`), so a submission is also a records file:
  ``orca-env compare --records`` reads it.

:func:`verify` reruns a submission and compares the rerun's rows and records with the
submitted ones byte for byte (the episodes of a bench depend on its seed only, not on the
workers or the backend); :mod:`orca_env.leaderboard` builds the tables from submissions.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import platform
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orca_env.bench import run_bench
from orca_env.records import (
    RECORDS_VERSION,
    SUBMISSION_FORMAT,
    dumps,
    read_records,
    records_to_json,
)

SUBMISSION_VERSION = 1
"""The ``version`` field of a submission file this code writes and reads."""

SUBMISSION_FIELDS: dict[str, str] = {
    "format": f"{SUBMISSION_FORMAT!r}",
    "version": f"{SUBMISSION_VERSION}",
    "orca_env": "the orca-env version that ran the bench",
    "command": "the command line that wrote the file",
    "platform": "python, numpy and numba versions and the machine (bit-identity is promised "
    "for the same versions)",
    "scenes": "the bench's scenes, in order",
    "policies": "the bench's policy specs, in order",
    "files": "per policy spec: {path: SHA-256} of the files it depends on ({} for a built-in)",
    "seed": "the bench seed (the test seed, 2, for the leaderboard)",
    "episodes": "episodes per scene x policy cell",
    "options": "environment options of every episode (noise, obstacle speed, ...)",
    "records_version": "the version of the records in cells (orca_env.records)",
    "rows": "the bench rows (orca-env bench --json)",
    "cells": "the per-episode records (orca-env bench --episodes-json)",
}
"""The fields of a submission file, in order, with their meaning (docs/benchmark.md)."""


def sha256_of(path: Path) -> str:
    """The SHA-256 (hex) of a file's bytes, or of a folder's files (their paths relative to
    it and their bytes, in sorted order)."""
    digest = hashlib.sha256()
    if path.is_dir():
        for file in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(file.relative_to(path).as_posix().encode() + b"\0")
            digest.update(hashlib.sha256(file.read_bytes()).digest())
    else:
        digest.update(path.read_bytes())
    return digest.hexdigest()


def policy_files(spec: str) -> list[Path]:
    """The files policy ``spec`` depends on beyond orca-env itself: a reference's file or
    module (``file.py:name``, ``module:Name``), or what a policy class's ``files(**options)``
    names (a residual's ``.zip`` and ``.json``, an RLlib checkpoint folder and its ``.json``);
    none for a built-in."""
    from baselines.registry import parse_policy_spec, policy_class
    from baselines.user import split_reference

    name, options = parse_policy_spec(spec)
    reference = split_reference(name)
    if reference is None:
        files = getattr(policy_class(spec), "files", None)
        return [Path(p) for p in files(**options)] if callable(files) else []
    where = reference[0]
    if where.endswith(".py"):
        return [Path(where)]
    found = importlib.util.find_spec(where)
    return [Path(found.origin)] if found is not None and found.origin else []


def file_hashes(policies: Sequence[str]) -> dict[str, dict[str, str]]:
    """``{spec: {path: SHA-256}}`` of :func:`policy_files` of every spec.

    Raises:
        ValueError: a file a policy depends on is missing (naming the policy and the file).
    """
    hashes: dict[str, dict[str, str]] = {}
    for spec in policies:
        mine: dict[str, str] = {}
        for path in policy_files(spec):
            if not path.exists():
                raise ValueError(f"policy {spec!r}: its file {path} is missing")
            mine[_shown(path)] = sha256_of(path)
        hashes[spec] = mine
    return hashes


def _shown(path: Path) -> str:
    """``path`` relative to the working folder where it lies under it (so a submission made
    in a clone verifies in another), else absolute."""
    resolved = path.resolve()
    try:
        return resolved.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(resolved)


def platform_fields() -> dict[str, str]:
    """The versions that bit-identity depends on: python, numpy, numba, and the machine."""
    import numba
    import numpy

    return {
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "machine": platform.machine(),
    }


def submission_document(
    rows: Sequence[Mapping[str, Any]],
    cells: Sequence[Mapping[str, Any]],
    *,
    scenes: Sequence[str],
    policies: Sequence[str],
    seed: int,
    episodes: int,
    options: Mapping[str, Any],
    command: str,
    version: str,
    files: Mapping[str, Mapping[str, str]] | None = None,
) -> dict[str, Any]:
    """A submission's content (fields :data:`SUBMISSION_FIELDS`) of a bench's ``rows`` and
    ``cells`` (:class:`orca_env.bench.BenchResult`) run with these arguments; ``files``: the
    policies' :func:`file_hashes` taken before the run (None: taken now)."""
    return {
        "format": SUBMISSION_FORMAT,
        "version": SUBMISSION_VERSION,
        "orca_env": version,
        "command": command,
        "platform": platform_fields(),
        "scenes": list(scenes),
        "policies": list(policies),
        "files": file_hashes(policies) if files is None else {k: dict(v) for k, v in files.items()},
        "seed": int(seed),
        "episodes": int(episodes),
        "options": dict(options),
        "records_version": RECORDS_VERSION,
        "rows": [dict(r) for r in rows],
        "cells": [dict(c) for c in cells],
    }


def submission_to_json(document: Mapping[str, Any]) -> str:
    """Strict JSON text of a submission: the header a key a line, one row a line, then the
    cells with one record a line (as a records file), newline-terminated."""
    head = {k: v for k, v in document.items() if k not in ("rows", "cells")}
    lines = ["{"]
    lines += [f"  {json.dumps(k)}: {dumps(v)}," for k, v in head.items()]
    rows = document["rows"]
    lines.append('  "rows": [')
    lines += ["    " + dumps(r) + ("," if i + 1 < len(rows) else "") for i, r in enumerate(rows)]
    lines.append("  ],")
    cells = records_to_json({"cells": document["cells"]}).splitlines()
    lines += cells[1:-1]  # the '"cells": [...]' block of a records file
    lines.append("}")
    return "\n".join(lines) + "\n"


def read_submission(path: str | Path) -> dict[str, Any]:
    """The submission in ``path``, checked (every field of :data:`SUBMISSION_FIELDS`, rows and
    cells for the same scene x policy pairs in the same order, the records' fields).

    Raises:
        ValueError: not JSON, not a submission, another version, a field missing or
            inconsistent; the message names the file and the field.
        OSError: the file cannot be read.
    """
    document = read_records(path)  # the records' checks, which accept a submission
    if document.get("format") != SUBMISSION_FORMAT:
        raise ValueError(
            f"{path}: not a submission (field 'format' must be {SUBMISSION_FORMAT!r}; "
            "orca-env bench --submission FILE writes one)"
        )
    if document.get("version") != SUBMISSION_VERSION:
        raise ValueError(
            f"{path}: field 'version' is {document.get('version')!r}; this orca-env reads "
            f"version {SUBMISSION_VERSION}"
        )
    for key in SUBMISSION_FIELDS:
        if key not in document:
            raise ValueError(f"{path}: field {key!r} missing")
    expected = [(s, p) for s in document["scenes"] for p in document["policies"]]
    for key in ("rows", "cells"):
        found = [(c.get("scene"), c.get("policy")) for c in document[key]]
        if found != expected:
            raise ValueError(
                f"{path}: field {key!r} holds the pairs {found}, not every scene x policy of "
                f"fields 'scenes' and 'policies' in order ({expected})"
            )
    missing = [p for p in document["policies"] if p not in document["files"]]
    if missing:
        raise ValueError(f"{path}: field 'files' has no entry for policy {missing[0]!r}")
    return document


@dataclass(frozen=True)
class Verdict:
    """What :func:`verify` found.

    Attributes:
        identical: the rerun's rows and records are the submitted bytes.
        cells: scene x policy cells compared.
        episodes: episode records compared.
        difference: the first difference, in words (None when identical): a changed policy
            file, or the first differing record (cell, episode, field, both values), or the
            first differing row field.
    """

    identical: bool
    cells: int
    episodes: int
    difference: str | None = None


def changed_files(document: Mapping[str, Any]) -> list[str]:
    """The policy files of a submission that are missing or whose SHA-256 differs now, in
    words (empty when every file is as submitted)."""
    changed = []
    for spec, files in document["files"].items():
        for name, digest in files.items():
            path = Path(name)
            if not path.exists():
                changed.append(f"policy {spec!r}: file {name} is missing")
            elif sha256_of(path) != digest:
                changed.append(f"policy {spec!r}: file {name} changed (SHA-256 differs)")
    return changed


def verify(document: Mapping[str, Any], workers: int = 1, progress: bool = False) -> Verdict:
    """Rerun the bench of ``document`` (:func:`read_submission`) with ``workers`` worker
    processes and compare its rows and records with the submitted ones.

    A changed or missing policy file is a difference found before anything runs.
    """
    cells = len(document["cells"])
    episodes = sum(len(c["episodes"]) for c in document["cells"])
    changed = changed_files(document)
    if changed:
        return Verdict(False, cells, episodes, changed[0])
    result = run_bench(
        document["scenes"],
        document["policies"],
        document["episodes"],
        seed=document["seed"],
        workers=workers,
        options=dict(document["options"]),
        progress=progress,
    )
    difference = first_difference(document, result.rows, result.cells)
    return Verdict(difference is None, cells, episodes, difference)


def first_difference(
    document: Mapping[str, Any],
    rows: Sequence[Mapping[str, Any]],
    cells: Sequence[Mapping[str, Any]],
) -> str | None:
    """The first difference between a submission's records and rows and a rerun's, in words,
    or None when their JSON texts are the same bytes."""
    for submitted, rerun in zip(document["cells"], cells, strict=True):
        where = f"{submitted['scene']} x {submitted['policy']}"
        for a, b in zip(submitted["episodes"], rerun["episodes"], strict=True):
            field = _differing_field(a, b)
            if field is not None:
                return f"{where}, episode {a['episode']}: {field}"
    for a, b in zip(document["rows"], rows, strict=True):
        field = _differing_field(a, b)
        if field is not None:
            return f"row {a['scene']} x {a['policy']}: {field}"
    return None


def _differing_field(submitted: Mapping[str, Any], rerun: Mapping[str, Any]) -> str | None:
    """``field 'K' was A, the rerun gives B`` for the first key whose JSON differs, or None
    when the two dicts' JSON texts are the same."""
    if dumps(submitted) == dumps(rerun):
        return None
    field = next(
        k for k in {**submitted, **rerun} if dumps(submitted.get(k)) != dumps(rerun.get(k))
    )
    return (
        f"field {field!r} was {dumps(submitted.get(field))}, the rerun gives "
        f"{dumps(rerun.get(field))}"
    )
