"""numba's on-disk cache for this package: never stale, never half-written.

numba keeps compiled machine code across processes (``cache=True``). Two of its habits would
let a process run code that is not what the sources say, and this module removes both; a third
is removed where the loops are made (``vqe.kernels.turns``, one name per specialisation).
docs/design.md ("Compiled code and its cache") tells the whole story.

1. **Stale code.** numba checks only the modification time and size of the file that defines
   a function, not the files of the functions it calls (and compiles into itself), nor the
   modules whose constants it reads: an upgrade that changed only ``vqe/kernels/index.py`` or
   ``vqe/adapt/stv.py`` would keep serving turn loops and chunk loops built from the old code.
   :func:`cache_dir` therefore keys the whole cache directory on a hash of the package's
   compiled sources (:func:`compiled_sources`: every module that imports numba, and every
   package module those import, transitively) and of the numba, llvmlite and numpy versions:
   any change there, including a reinstall with other sources and identical timestamps,
   starts a fresh directory (a few minutes of compiling, once). Modules outside that set (the
   sweep driver, the records) cannot change compiled code and leave the cache alone.
2. **Concurrent writes.** numba saves an entry by reading the function's index file, picking
   the first data-file number the index does not name, writing the index, then the data file.
   Two processes compiling two signatures of one function at once (two loky workers, two
   sweeps) can both pick number 1: the index then names one signature and the data file holds
   the other's code. :func:`serialize_cache_io` makes each save, and each load, one critical
   section across processes (``fcntl.flock`` on a lock file beside the index), so an index
   entry and its data file are always written together and read together.

Base directory: ``$NUMBA_CACHE_DIR`` if set, else ``~/.cache/vqe/numba``.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import os
import re
from pathlib import Path

import llvmlite
import numba
import numpy

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no advisory locks, numba's own behaviour
    fcntl = None

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the vqe package


def _module_file(root: Path, module: str) -> Path | None:
    """The file of ``module`` (a dotted name, ``vqe.kernels.turns``) under ``root`` (the ``vqe``
    directory), if any."""
    parts = module.split(".")[1:]
    for candidate in (root.joinpath(*parts).with_suffix(".py") if parts else None,
                      root.joinpath(*parts, "__init__.py")):
        if candidate is not None and candidate.is_file():
            return candidate
    return None


def _imports(root: Path, path: Path) -> set[Path]:
    """Package files that ``path`` imports (absolute ``vqe.`` and relative imports, and
    ``from package import submodule``)."""
    parts = path.relative_to(root).with_suffix("").parts
    here = [root.name, *parts] if parts[-1] != "__init__" else [root.name, *parts[:-1]]
    package = here if parts[-1] == "__init__" else here[:-1]
    names: list[str] = []
    for node in ast.walk(ast.parse(path.read_bytes())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = (package[: len(package) - node.level + 1] if node.level else [])
            module = ".".join(base + ([node.module] if node.module else []))
            names.append(module)
            names += [f"{module}.{a.name}" for a in node.names]
    found = {_module_file(root, n) for n in names if n == root.name or
             n.startswith(root.name + ".")}
    return {f for f in found if f is not None}


def compiled_sources(root: Path = PACKAGE_ROOT) -> list[Path]:
    """The modules under ``root`` whose source can change compiled code: those that import
    numba, and every package module they import, transitively; sorted."""
    files = sorted(root.rglob("*.py"))
    todo = [p for p in files if re.search(rb"^\s*(import|from)\s+numba\b", p.read_bytes(),
                                          re.MULTILINE)]
    seen = set(todo)
    while todo:
        for dep in _imports(root, todo.pop()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return sorted(seen)


def source_digest(root: Path = PACKAGE_ROOT) -> str:
    """SHA-256 (16 hex digits) of :func:`compiled_sources` (paths and contents, in sorted
    order) and of the numba, llvmlite and numpy versions."""
    digest = hashlib.sha256()
    for path in compiled_sources(root):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    for module in (numba, llvmlite, numpy):
        digest.update(f"{module.__name__}={module.__version__}\0".encode())
    return digest.hexdigest()[:16]


def cache_dir(root: Path = PACKAGE_ROOT) -> str:
    """The cache directory of the sources under ``root``: ``<base>/<source_digest(root)>``."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "vqe", "numba")
    return os.path.join(base, source_digest(root))


def _locked(method, exclusive: bool):
    """``method`` of numba's IndexDataCacheFile run under a lock on ``<index file>.lock``."""

    @functools.wraps(method)
    def run(self, *args):
        index = getattr(self, "_index_path", None)
        fd = -1
        if index is not None and os.path.isdir(os.path.dirname(index)):
            try:
                fd = os.open(index + ".lock", os.O_RDWR | os.O_CREAT, 0o644)
            except OSError:  # a read-only cache: numba only reads it, nothing to serialize
                fd = -1
        if fd < 0:
            return method(self, *args)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
            return method(self, *args)
        finally:
            os.close(fd)  # releases the lock

    run.vqe_serialized = True
    return run


def serialize_cache_io() -> bool:
    """Wrap numba's cache-entry save (exclusive) and load (shared) in a cross-process lock.
    Idempotent; returns whether the lock is in place (False where numba's cache file class is
    not the one this was written for, or the platform has no ``fcntl``)."""
    try:
        from numba.core.caching import IndexDataCacheFile
    except ImportError:  # pragma: no cover - a numba without this class
        return False
    save, load = getattr(IndexDataCacheFile, "save", None), getattr(IndexDataCacheFile, "load",
                                                                    None)
    if fcntl is None or save is None or load is None:
        return False
    if not getattr(save, "vqe_serialized", False):
        IndexDataCacheFile.save = _locked(save, exclusive=True)
    if not getattr(load, "vqe_serialized", False):
        IndexDataCacheFile.load = _locked(load, exclusive=False)
    return True


def configure() -> None:
    """Point numba at :func:`cache_dir` and serialize its cache I/O; run before any compiled
    function of the package is defined (``vqe/__init__.py`` does)."""
    numba.config.CACHE_DIR = cache_dir()
    serialize_cache_io()
