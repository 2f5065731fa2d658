"""File locks (``fcntl.flock``) that let several sweep drivers share one ``results_dir``.

A driver holds a sweep point's lock from the moment it submits the point's first trial until
it has written the point's file, and re-reads the point's records after taking the lock, so two
drivers never compute or write the same point at once. Locks die with their process (SIGKILL
included): no stale lock files to clean. Local filesystems only (flock is not reliable on NFS).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path


class Claim:
    """An exclusive lock on one lock file; not re-entrant."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._fd: int | None = None

    def try_acquire(self) -> bool:
        """Take the lock if free; False if another process (or Claim) holds it."""
        return self._acquire(blocking=False)

    def acquire(self) -> None:
        """Wait for the lock."""
        self._acquire(blocking=True)

    def _acquire(self, blocking: bool) -> bool:
        assert self._fd is None, "already held"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(fd)
            return False
        self._fd = fd
        return True

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


@contextlib.contextmanager
def locked(path: str | os.PathLike) -> Iterator[None]:
    """Hold the lock on ``path`` for the duration of the block (waits for it)."""
    claim = Claim(path)
    claim.acquire()
    try:
        yield
    finally:
        claim.release()
