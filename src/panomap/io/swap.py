"""Replace a whole output folder at once: a stage builds its new folder beside the old one and
swaps it in, so a reader sees the old folder or the new one, never a mix.

``instances`` once wrote its car meshes one by one into ``RUN/instances``: killed half-way it
left new ``1.ply`` and ``2.ply`` beside the old ``3-5.ply`` and ``instances.json``, and
``eval-instances`` scored the mix. Files derived from the old folder (its ``eval.json``) go with
it. On Linux the swap is one ``renameat2(RENAME_EXCHANGE)`` call; where that is missing it is two
renames, between which the folder is briefly absent (a reader then refuses, which is safe).
Callers hold the run's lock, so the leftovers of a killed swap can be removed without asking
whose they are.
"""

from __future__ import annotations

import ctypes
import glob
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from panomap.errors import DataError
from panomap.io.atomic import fsync_path

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one step; False where the kernel or libc cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    return renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b),
                     _RENAME_EXCHANGE) == 0


def _leftovers(target: Path) -> list[Path]:
    name = glob.escape(target.name)
    return [*target.parent.glob(f".{name}.new-*"), *target.parent.glob(f".{name}.old-*")]


def remove_leftovers(target: Path) -> None:
    """Remove the staging folders a killed writer of ``target`` left (links are unlinked)."""
    for p in _leftovers(target):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)


def swap_in(stage: Path, target: Path) -> None:
    """Put the finished folder ``stage`` at ``target``; the old ``target`` is removed."""
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise DataError(f"{target}: is not a plain folder; panomap replaces only its own "
                        "output folders, so move it away.")
    for p in sorted(stage.rglob("*")):
        fsync_path(p)
    fsync_path(stage)
    if not target.exists():
        os.rename(stage, target)
    elif _exchange(stage, target):
        shutil.rmtree(stage)  # the old folder, under the stage's name now
    else:
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.rename(target, old / target.name)
        os.rename(stage, target)
        shutil.rmtree(old)
    fsync_path(target.parent)


@contextmanager
def new_folder(target: Path) -> Iterator[Path]:
    """An empty private folder beside ``target`` to fill; when the block ends without an error
    it replaces ``target`` whole, and on an error it is removed and ``target`` is untouched."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_leftovers(target)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=target.parent))
    os.chmod(stage, 0o755)  # mkdtemp's 0700 would make the outputs private to this user
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    swap_in(stage, target)
