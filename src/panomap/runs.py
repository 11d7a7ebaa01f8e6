"""Timestamped run folders that hold the resolved config next to the results."""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path

from panomap.config import Config, dump_config


def new_run_dir(out: Path | None, base: Path = Path("results")) -> Path:
    """``out`` if given, else ``results/<timestamp>/``; also points ``results/latest`` at it."""
    if out is None:
        stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        out = base / stamp
        out.mkdir(parents=True, exist_ok=True)
        latest = base / "latest"
        if latest.is_symlink() or latest.exists():
            latest.unlink()
        os.symlink(stamp, latest)
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_resolved_config(run_dir: Path, cfg: Config) -> Path:
    """Write ``run_dir/config.yaml``: every field, defaults included, so the run can be repeated."""
    path = run_dir / "config.yaml"
    dump_config(cfg, path)
    return path
