"""``panomap baseline tsdf DATA``: the baselines, scored by the same evaluation as panomap."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options

baseline_app = typer.Typer(help="Baselines scored by the same evaluation.", no_args_is_help=True)


@baseline_app.command("tsdf")
def tsdf_command(
    data: Annotated[Path, typer.Argument(help="A dataset root (SemanticKITTI layout or folder).")],
    voxel_m: Annotated[float, typer.Option("--voxel-m", help="TSDF voxel size.")] = 0.1,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Output folder (default results/tsdf-<time>/).")] = None,
    sequence: Annotated[str, typer.Option("--sequence", "-s", help="Sequence to fuse.")] = "00",
    config: options.Config = None,
    sets: options.Set = None,
    gt: Annotated[
        Path | None, typer.Option("--gt", help="Ground truth (default DATA/ground_truth).")
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace what --out already holds.")
    ] = False,
) -> None:
    """Fuse the keyframes with Open3D's VoxelBlockGrid TSDF, mesh and evaluate it.

    Keyframes, range limits and dynamic removal come from the config (default cpu, as `map`).
    """
    from rich.console import Console

    from panomap.errors import ConfigError
    from panomap.eval.table import print_results
    from panomap.run import Run

    if voxel_m <= 0:
        raise ConfigError(f"--voxel-m must be positive, not {voxel_m:g}.")
    cfg = options.resolve(config, sets)
    run = Run.create(out, cfg, data, sequence, overwrite=overwrite, latest=False, prefix="tsdf-")
    res = run.tsdf_baseline(voxel_m, gt, out=run)
    if res is not None:
        print_results({"tsdf": res}, f"TSDF {voxel_m:g} m")
    Console().print(f"wrote {run.root}")


def register(app: typer.Typer) -> None:
    app.add_typer(baseline_app, name="baseline")
