"""Timestamped run folders that hold the resolved config next to the results."""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path

from panomap.config import Config, dump_config


def new_run_dir(out: Path | None, base: Path = Path("results")) -> Path:
    """``out`` if given, else ``results/<timestamp>/``; also points ``results/latest`` at it.

    Two runs started in the same second get ``<timestamp>_2`` and so on, never one shared folder.
    """
    if out is None:
        stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        base.mkdir(parents=True, exist_ok=True)
        out, n = base / stamp, 1
        while True:
            try:
                out.mkdir()
                break
            except FileExistsError:
                n += 1
                out = base / f"{stamp}_{n}"
        # Swap the link in one step, so a reader never finds results/latest missing.
        tmp = base / f".latest.{os.getpid()}"
        tmp.unlink(missing_ok=True)
        os.symlink(out.name, tmp)
        os.replace(tmp, base / "latest")
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_resolved_config(run_dir: Path, cfg: Config) -> Path:
    """Write ``run_dir/config.yaml``: every field, defaults included, so the run can be repeated."""
    path = run_dir / "config.yaml"
    dump_config(cfg, path)
    return path
