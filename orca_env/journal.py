"""The bench's journal: finished episode batches kept on disk, so an interrupted run resumes.

A bench (or sweep) given a journal folder writes each finished worker task (an episode batch,
or one episode) there as it completes, one file per task, atomically
(:func:`orca_env.files.write_atomic`). A rerun of the same command with ``resume=True`` takes
the tasks found there instead of running them again; the rows and records are then the same,
to the byte, as those of a run that was never interrupted (episodes depend on their seeds only,
and the journal keeps every episode's metrics exactly, as a pickle). A task's file name is a
hash of everything that defines it (scene, policy spec, episode seeds, options and the
orca-env version), so a journal is only ever reused by the task it was written for. The
journal is removed once the run's results are written.

Journals are pickles: resume only from a journal this machine's runs wrote (as with model
files, unpickling runs code).
"""

from __future__ import annotations

import functools
import hashlib
import json
import pickle
import shutil
from pathlib import Path
from typing import Any

from orca_env.files import write_atomic

SUFFIX = ".batch.pkl"
"""The suffix of a finished task's file in a journal folder."""


class JournalError(ValueError):
    """A journal that cannot be used as asked (it holds an interrupted run and ``resume`` was
    not given, or it is not a folder)."""


class Journal:
    """A folder of finished bench tasks (module docstring).

    Args:
        folder: where the tasks' files go (made if missing).
        resume: take the tasks already there; without it a folder that holds finished tasks is
            refused (JournalError), so that an interrupted run is never lost or mixed in by
            accident.
    """

    def __init__(self, folder: str | Path, resume: bool = False) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise JournalError(f"journal {self.folder}: is a file, not a folder")
        found = sorted(self.folder.glob(f"*{SUFFIX}")) if self.folder.is_dir() else []
        if found and not resume:
            raise JournalError(
                f"journal {self.folder} holds {len(found)} finished batch(es) of an interrupted "
                "run: rerun the same command with --resume to continue it, or delete the folder"
            )
        self.folder.mkdir(parents=True, exist_ok=True)
        self.kept = 0  # tasks taken from the folder instead of run
        self.written = 0  # tasks this run finished and wrote

    def _path(self, task: Any) -> Path:
        fields = {"task": type(task).__name__, **vars(task), "version": _version()}
        text = json.dumps(fields, sort_keys=True, default=repr)
        return self.folder / (hashlib.sha256(text.encode()).hexdigest()[:32] + SUFFIX)

    def get(self, task: Any) -> list[dict[str, Any]] | None:
        """The episodes of ``task`` if the journal holds them, else None."""
        path = self._path(task)
        if not path.is_file():
            return None
        with open(path, "rb") as f:
            episodes: list[dict[str, Any]] = pickle.load(f)
        self.kept += 1
        return episodes

    def put(self, task: Any, episodes: list[dict[str, Any]]) -> None:
        """Keep the finished ``task``'s episodes (atomically)."""
        write_atomic(self._path(task), pickle.dumps(episodes, protocol=pickle.HIGHEST_PROTOCOL))
        self.written += 1

    def remove(self) -> None:
        """Delete the folder (the run's results are written: nothing is left to resume)."""
        shutil.rmtree(self.folder, ignore_errors=True)


@functools.cache
def _version() -> str:
    """The installed orca-env's version ('unknown' when it runs from a plain checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("orca-env")
    except PackageNotFoundError:
        return "unknown"


class Interrupted(KeyboardInterrupt):
    """A bench stopped by Ctrl-C (SIGINT) or SIGTERM, its finished tasks kept in ``journal``
    (None: the run had none, and its work is lost)."""

    def __init__(self, done: int, total: int, journal: Journal | None) -> None:
        self.done, self.total, self.journal = done, total, journal
        if journal is None:
            where = "no journal was kept (give --journal DIR to keep finished batches)"
        else:
            where = f"kept in {journal.folder}; rerun the same command with --resume to continue"
        super().__init__(f"interrupted after {done} of {total} episode batches: {where}")
