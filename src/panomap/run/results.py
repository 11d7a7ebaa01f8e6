"""The results folder that runs land in by default: a fresh timestamped folder per run, and
``results/latest`` pointing at the newest."""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path


def timestamped_dir(base: Path, prefix: str = "") -> Path:
    """``base/<prefix><timestamp>``, created; two runs started in the same second get ``_2`` and
    so on, never one shared folder."""
    stamp = prefix + datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    base.mkdir(parents=True, exist_ok=True)
    out, n = base / stamp, 1
    while True:
        try:
            out.mkdir()
            return out
        except FileExistsError:
            n += 1
            out = base / f"{stamp}_{n}"


def point_latest(run_dir: Path) -> None:
    """Point ``results/latest`` (next to ``run_dir``) at it, in one step, so a reader never finds
    the link missing."""
    base = run_dir.parent
    tmp = base / f".latest.{os.getpid()}"
    tmp.unlink(missing_ok=True)
    os.symlink(run_dir.name, tmp)
    os.replace(tmp, base / "latest")
