"""Result files written whole or not at all.

Every result the project writes (bench and sweep JSON and markdown, per-episode records,
``reproduce``'s outputs, figures, model files and their JSON) goes through :func:`write_atomic`
or :func:`atomic_path`: the content is written to a temporary file in the target's folder and
renamed onto the target, so a failed write (a full disk, a file-size limit, an interrupt) leaves
the earlier file as it was and raises an ``OSError`` that names the target.
:func:`check_writable` proves a target can be written that way before a long run starts.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

_UMASK = os.umask(0o022)
os.umask(_UMASK)  # read once: the mode a new result file gets is 0o666 minus it


def _failed(path: Path, err: OSError) -> OSError:
    reason = err.strerror or str(err)
    return OSError(err.errno, f"cannot write {path}: {reason}")


def temporary_beside(path: str | os.PathLike[str]) -> Path:
    """A new empty file in ``path``'s folder, named after it (same suffix, hidden); OSError
    naming ``path`` when none can be made."""
    target = Path(path)
    try:
        handle, name = tempfile.mkstemp(
            dir=target.parent, prefix=f".{target.name}.", suffix=f".tmp{target.suffix}"
        )
    except OSError as err:
        raise _failed(target, err) from None
    os.close(handle)
    return Path(name)


def publish(temporary: Path, path: str | os.PathLike[str]) -> None:
    """Rename the written ``temporary`` onto ``path`` (an earlier file keeps its permissions;
    a new one gets the umask's); on failure ``temporary`` is removed and OSError names
    ``path``."""
    target = Path(path)
    try:
        if target.exists():
            os.chmod(temporary, stat.S_IMODE(target.stat().st_mode))
        else:
            os.chmod(temporary, 0o666 & ~_UMASK)
        os.replace(temporary, target)
    except OSError as err:
        temporary.unlink(missing_ok=True)
        raise _failed(target, err) from None


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` (:func:`temporary_beside`) for the block to write; when
    the block ends without an error it is renamed onto ``path`` (:func:`publish`), else
    removed and ``path`` left as it was.

    Raises:
        OSError: naming ``path``, when the temporary file cannot be made, written or renamed.
    """
    temporary = temporary_beside(path)
    try:
        yield temporary
    except OSError as err:
        temporary.unlink(missing_ok=True)
        raise _failed(Path(path), err) from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    publish(temporary, path)


def write_atomic(path: str | os.PathLike[str], content: str | bytes) -> Path:
    """Write ``content`` (text as UTF-8, or bytes) to ``path`` through :func:`atomic_path`;
    returns the path. Raises OSError naming ``path``; the earlier file is then unchanged."""
    target = Path(path)
    data = content.encode() if isinstance(content, str) else content
    with atomic_path(target) as temporary, open(temporary, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    return target


def check_writable(path: str | os.PathLike[str]) -> Path:
    """Prove that :func:`write_atomic` can write ``path``: an existing target must be a regular
    file (a device such as ``/dev/full`` cannot be replaced), and a temporary file can be made
    (and is removed again) in its folder, which must exist. Returns the path.

    Raises:
        OSError: naming ``path`` and why it cannot be written.
    """
    target = Path(path)
    if target.exists() and not target.is_file():
        kind = "a folder" if target.is_dir() else "not a regular file"
        raise OSError(
            f"cannot write {target}: it is {kind} (results are written to a temporary file "
            "beside it and renamed into place)"
        )
    temporary_beside(target).unlink()
    return target


def copy_atomic(source: str | os.PathLike[str], target: str | os.PathLike[str]) -> Path:
    """Copy the file ``source`` onto ``target`` through :func:`atomic_path`; returns the target."""
    import shutil

    with atomic_path(target) as temporary:
        shutil.copyfile(source, temporary)
    return Path(target)
