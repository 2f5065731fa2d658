"""Compiled (numba) turn loops and the store operations they call.

numba caches compiled code per machine (``cache=True``), but its cache only watches the file
that defines a function, not the files it calls into. We therefore key the cache directory on a
hash of every source file of this package, so an edit anywhere here recompiles everything once.
Base directory: ``$NUMBA_CACHE_DIR`` if set, else ``~/.cache/vqe/numba``.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba


def _cache_dir() -> str:
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for path in sorted(here.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    digest.update(numba.__version__.encode())
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "vqe", "numba"
    )
    return os.path.join(base, digest.hexdigest()[:16])


numba.config.CACHE_DIR = _cache_dir()
