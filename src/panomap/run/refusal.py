"""A refused command leaves no half-made run folder behind.

``map --odometry kissicp`` (a typo), ``map --resume`` on a folder that does not exist, or a
config refused after the folder was made used to leave config.yaml, run.json and the lock in a
new folder, so the corrected command was then refused in turn ("holds a run already"). A
folder that this command created and that holds no result yet is removed again when the
command fails; one that existed before, or that already holds a checkpoint, is kept.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from panomap.run.folder import RunFolder
from panomap.runlock import run_lock


@contextmanager
def locked_run_folder(out: str | Path) -> Iterator[Path]:
    """:func:`panomap.runlock.run_lock` on ``out``, removing ``out`` again if this call made it
    and the block fails before the run holds any result."""
    out = Path(out)
    made = not out.exists() and not out.is_symlink()
    with run_lock(out) as lock:
        try:
            yield lock
        except BaseException:
            if made and out.is_dir() and not RunFolder(out).holds_results():
                shutil.rmtree(out, ignore_errors=True)
            raise
