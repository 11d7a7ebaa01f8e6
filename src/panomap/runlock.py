"""One writer per run folder: ``RUN/.panomap.lock`` holds the writer's PID under an flock.

The kernel drops an flock when its process dies, however it dies (kill -9 included), so a lock
left behind by a dead writer can never block a new one: the file is still there, with the dead
PID in it, and the new writer takes it over with a warning. A live writer's lock makes a second
writer stop with one sentence naming the folder and the PID.
"""

from __future__ import annotations

import errno
import fcntl
import functools
import os
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from panomap.errors import ConfigError, DataError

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


def _open_lock(path: Path) -> int:
    """The lock file's descriptor; a link (never followed) or a folder at its name, as a shared
    folder could hold, is one sentence instead of an OSError."""
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as err:
        if path.is_symlink() or err.errno == errno.ELOOP:
            what = "is a link"
        elif path.is_dir() or err.errno == errno.EISDIR:
            what = "is a folder"
        else:
            what = f"cannot be opened ({err.strerror})"
        raise DataError(f"{path}: {what}, not the run's lock file; remove it and run the "
                        "command again.") from None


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
    fd = _open_lock(path)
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


def locked(method: Callable) -> Callable:
    """A method of a run (anything with ``.root``) that writes to it runs under its lock, so
    two stages never write one run folder at once (mesh beside map --overwrite once left a
    mesh of the old model next to the new model)."""
    @functools.wraps(method)
    def under_lock(self, *args, **kwargs):
        with run_lock(self.root):
            return method(self, *args, **kwargs)
    return under_lock
