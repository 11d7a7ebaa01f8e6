"""``panomap demo``: the README's main command (``make demo``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def demo(
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Run folder (default results/<time>/).")
    ] = None,
    preset: Annotated[str, typer.Option("--preset", help="City: tiny | small.")] = "small",
    seed: Annotated[int, typer.Option("--seed")] = 0,
    config: Annotated[str, typer.Option("--config", "-c", help="Mapping config.")] = "cpu",
    tsdf_voxel_m: Annotated[float, typer.Option("--tsdf-voxel-m")] = 0.1,
    resume: Annotated[
        bool, typer.Option("--resume", help="Keep stages whose outputs exist in --out.")
    ] = False,
) -> None:
    """Simulate a city, map it, mesh it, evaluate it next to a TSDF baseline, render it."""
    from panomap.demo import run_demo

    run_demo(out=out, preset=preset, seed=seed, config=config, tsdf_voxel_m=tsdf_voxel_m,
             resume=resume)


def register(app: typer.Typer) -> None:
    app.command("demo")(demo)
