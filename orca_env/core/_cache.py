"""Keep numba's on-disk cache of the compiled core consistent with the core's sources.

numba keys a cached function on its own source file only, so editing a callee in another file
(say ``neighbors.py``) leaves the cached caller (``solver.py``) running the old callee. Before
the compiled modules are imported, this drops the cache files in ``core/__pycache__`` whenever
the combined hash of the core's sources changed. It touches nothing but those files.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_CORE = Path(__file__).resolve().parent
_STAMP = "orca_env_core_sources.sha256"


def sources_digest() -> str:
    """SHA-256 over every ``.py`` file of the core, in name order."""
    digest = hashlib.sha256()
    for path in sorted(_CORE.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale_cache() -> bool:
    """Delete the core's numba cache files if the sources changed; True when it deleted any."""
    cache_dir = _CORE / "__pycache__"
    stamp = cache_dir / _STAMP
    current = sources_digest()
    try:
        if stamp.read_text() == current:
            return False
    except OSError:
        pass
    dropped = False
    try:
        cache_dir.mkdir(exist_ok=True)
        for pattern in ("*.nbi", "*.nbc"):
            for path in cache_dir.glob(pattern):
                path.unlink()
                dropped = True
        stamp.write_text(current)
    except OSError:  # a read-only install: its sources do not change either
        return False
    return dropped
