"""``panomap demo``: the README's main command (``make demo``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options


def demo(
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Run folder (default results/<time>/).")
    ] = None,
    preset: Annotated[str | None, typer.Option(
        "--preset", help="City to simulate: tiny | small (default: sim.preset, small).")] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="Simulator seed, same seed same city (default: sim.seed, 0).")] = None,
    config: Annotated[str, typer.Option(
        "--config", "-c", help="Mapping config: a preset (cpu, paper) or a YAML file.")] = "cpu",
    sets: options.Set = None,
    tsdf_voxel_m: Annotated[float, typer.Option(
        "--tsdf-voxel-m", help="Voxel size of the TSDF baseline.")] = 0.1,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Keep the stages whose outputs exist in --out (default: the run "
        "results/latest points at).")] = False,
) -> None:
    """Simulate a city, map it, mesh it, evaluate it next to a TSDF baseline, render it."""
    from panomap.demo import run_demo

    run_demo(out=out, preset=preset, seed=seed, config=config, tsdf_voxel_m=tsdf_voxel_m,
             resume=resume, sets=sets)


def register(app: typer.Typer) -> None:
    app.command("demo")(demo)
