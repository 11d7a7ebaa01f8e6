"""Atomic, durable file writes: the data goes to a temp file next to the target, is fsynced, then
moved onto the real name with ``os.replace`` and the folder is fsynced too.

The temp lives in a fresh private folder (``tempfile.mkdtemp``: a new name, created exclusively,
mode 0700) beside the target. A fixed temp name would let a shared run folder plant a link there
(``scene.ply.tmp -> ~/.bashrc``) and make the write land on the link's target; a folder that did
not exist a moment ago can hold no link. A target that is itself a link is refused.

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
import tempfile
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


_SCRATCH_SUFFIX = ".tmp"


def scratch_prefix(path: Path) -> str:
    """The start of the private temp folders' names for ``path`` (``.scene.ply.<pid>.``)."""
    return f".{path.name}.{os.getpid()}."


_SWEPT: set[str] = set()  # folders whose dead writers' temps this process has removed


def _remove_stale_scratch(folder: Path) -> None:
    """Remove the temp folders that killed writers left in ``folder`` (``.NAME.PID.XXX.tmp``
    whose PID no longer runs); a link among them is unlinked, never followed. Once per folder
    and process: a folder of many outputs (the simulator's spill parts) would otherwise be
    listed again on every write."""
    key = os.path.realpath(folder)
    if key in _SWEPT:
        return
    _SWEPT.add(key)
    with os.scandir(folder) as entries:
        names = [e.name for e in entries]
    for name in names:
        if not (name.startswith(".") and name.endswith(_SCRATCH_SUFFIX)):
            continue
        parts = name[1:-len(_SCRATCH_SUFFIX)].rsplit(".", 2)  # NAME, PID, mkdtemp's letters
        if len(parts) == 3 and parts[1].isdigit() and not _alive(int(parts[1])):
            _remove(Path(folder) / name)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True  # another thread of this process may be writing it now
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def atomic_write(path: Path, write: Callable[[Path], object], suffix: str = "",
                 same_name: bool = False) -> Path:
    """Call ``write(tmp)``, fsync ``tmp``, move it onto ``path`` and fsync the folder.

    ``tmp`` sits in a new private folder next to ``path`` and is named after it (with
    ``suffix`` appended, for writers that choose the format from it: ``.npz`` for numpy,
    ``.ply``/``.pcd`` for Open3D; ``same_name`` keeps the name exactly, for writers that record
    their file's name inside it, as a ROS 2 bag names its database after its folder). ``write``
    may make a file or a folder. The parent folder is created; the temp folder is removed
    whatever happens. A ``path`` that is a link is refused. Returns ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_symlink():
        raise DataError(f"{path}: is a link to {os.path.realpath(path)}; panomap does not write "
                        "through links, so replace it with a plain file.")
    _remove_stale_scratch(path.parent)
    scratch = Path(tempfile.mkdtemp(prefix=scratch_prefix(path), suffix=_SCRATCH_SUFFIX,
                                    dir=path.parent))
    name = path.name if same_name or path.name.endswith(suffix) else path.name + suffix
    tmp = scratch / name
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


def open_new(path: Path):
    """A binary file handle on a new ``path``, for scratch files that are not outputs: a leftover
    under the name is unlinked (never followed) and the file is created exclusively, without
    following links, so a planted link there cannot redirect the write."""
    path = Path(path)
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    return os.fdopen(fd, "wb")


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    def write(tmp: Path) -> None:
        with open_new(tmp) as fh:  # O_EXCL | O_NOFOLLOW inside the private folder as well
            fh.write(data)

    return atomic_write(path, write)


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))
