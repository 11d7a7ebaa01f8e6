"""One writer per run folder: ``RUN/.panomap.lock`` holds the writer's PID under an flock.

The kernel drops an flock when its process dies, however it dies (kill -9 included), so a lock
left behind by a dead writer can never block a new one: the file is still there, with the dead
PID in it, and the new writer takes it over with a warning. A live writer's lock makes a second
writer stop with one sentence naming the folder and the PID.
"""

from __future__ import annotations

import fcntl
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from panomap.errors import ConfigError

LOCK_NAME = ".panomap.lock"
# Locks this process holds, so a command and the Run stage it calls can both take the lock
# (a second flock from the same process on another descriptor would refuse itself).
_HELD: dict[Path, int] = {}


class StaleLockWarning(UserWarning):
    """A run folder's lock was left by a process that no longer runs."""


def _read_pid(fd: int) -> int | None:
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 64).decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None


@contextmanager
def run_lock(run_dir: Path) -> Iterator[Path]:
    """Hold the run folder's lock for the ``with`` block; refuses a folder another live process
    is writing."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / LOCK_NAME
    key = path.resolve()
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield path
        finally:
            _HELD[key] -= 1
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _read_pid(fd)
            who = f"process {pid}" if pid else "another process"
            raise ConfigError(f"{run_dir}: is being written by {who} (lock file {LOCK_NAME}); "
                              "wait for it to finish, or use another folder.") from None
        old = _read_pid(fd)
        if old is not None and old != os.getpid():
            warnings.warn(f"{run_dir}: took over the lock left by process {old}, which no longer "
                          "runs (it was killed or crashed).", StaleLockWarning, stacklevel=3)
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, f"{os.getpid()}\n".encode())
        os.fsync(fd)
        _HELD[key] = 1
        try:
            yield path
        finally:
            del _HELD[key]
            # Empty the file before unlocking: a PID left in it means the writer did not finish.
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
