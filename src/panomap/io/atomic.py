"""Atomic file writes: the data goes to a temp file next to the target, then ``os.replace``.

A crash or a failed writer therefore never leaves a half-written file under the real name, which
a resumed run or a reader would otherwise take as complete.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


def atomic_write(path: Path, write: Callable[[Path], object], suffix: str = "") -> Path:
    """Call ``write(tmp)``, then move ``tmp`` onto ``path``; returns ``path``.

    ``suffix`` ends the temp name, for writers that choose the format from it (``.npz`` for
    numpy, ``.ply``/``.pcd`` for Open3D). The parent folder is created; a temp file left by a
    failing writer is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.tmp{suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text))
