"""Atomic, durable file writes: the data goes to a temp file next to the target, is fsynced, then
moved onto the real name with ``os.replace`` and the folder is fsynced too.

A crash, a kill or a failed writer therefore never leaves a half-written file under the real name,
which a resumed run or a reader would otherwise take as complete; and after a power cut the file
is either the old one or the new one (without the fsyncs the rename can reach the disk before the
data, leaving an empty file under the real name). A write that fails for lack of space (a full
disk, a file-size limit) is one :class:`~panomap.errors.DataError` sentence, and the previous file
is left as it was.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
from collections.abc import Callable
from pathlib import Path

from panomap.errors import DataError

_NO_SPACE = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT}


def fsync_path(path: Path) -> None:
    """Flush a file's (or a folder's) data to the disk."""
    flags = os.O_RDONLY | (os.O_DIRECTORY if Path(path).is_dir() else 0)
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_tree(path: Path) -> None:
    """fsync a file, or every file and folder under a folder (a ROS 2 bag is a folder)."""
    if path.is_dir():
        for p in sorted(path.rglob("*")):
            if p.is_file() or p.is_dir():
                fsync_path(p)
    fsync_path(path)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _no_space(path: Path, err: OSError) -> DataError:
    why = "the disk is full" if err.errno == errno.ENOSPC else "the file-size limit was reached"
    if err.errno == errno.EDQUOT:
        why = "the disk quota is exceeded"
    return DataError(f"{path}: could not be written because {why}; the previous file, if any, "
                     "is left unchanged.")


def atomic_write(path: Path, write: Callable[[Path], object], suffix: str = "",
                 same_name: bool = False) -> Path:
    """Call ``write(tmp)``, fsync ``tmp``, move it onto ``path`` and fsync the folder.

    ``suffix`` ends the temp name, for writers that choose the format from it (``.npz`` for
    numpy, ``.ply``/``.pcd`` for Open3D). ``same_name`` puts the temp in a hidden sibling folder
    under ``path``'s own name instead, for writers that record their file's name inside it (a
    ROS 2 bag names its database after its folder). ``write`` may make a file or a folder. The
    parent folder is created; a temp left by a failing writer is removed. Returns ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if same_name:
        scratch = path.with_name(f".{path.name}.tmp")
        _remove(scratch)  # left by a killed writer
        scratch.mkdir()
        tmp = scratch / path.name
    else:
        scratch = tmp = path.with_name(f"{path.name}.tmp{suffix}")
    # A file-size limit (ulimit -f) would kill the process with SIGXFSZ before Python sees the
    # error; ignoring the signal turns it into EFBIG, which is reported below like a full disk.
    if hasattr(signal, "SIGXFSZ"):
        with contextlib.suppress(ValueError):  # not the main thread: the default action stays
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        write(tmp)
        _fsync_tree(tmp)
        os.replace(tmp, path)
        fsync_path(path.parent)
    except OSError as err:
        if err.errno in _NO_SPACE:
            raise _no_space(path, err) from None
        raise
    finally:
        _remove(scratch)
    return path


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text))
