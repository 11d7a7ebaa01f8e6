"""``panomap baseline tsdf|siren DATA``: the baselines, scored by the same evaluation as panomap."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options

baseline_app = typer.Typer(help="Baselines scored by the same evaluation.", no_args_is_help=True)


@baseline_app.command("tsdf")
def tsdf_command(
    data: options.Data,
    voxel_m: Annotated[float, typer.Option("--voxel-m", help="TSDF voxel size.")] = 0.1,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Output folder (default results/tsdf-<time>/).")] = None,
    sequence: options.Sequence = "00",
    config: options.Config = None,
    sets: options.Set = None,
    gt: options.GroundTruth = None,
    overwrite: options.Overwrite = False,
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


@baseline_app.command("siren")
def siren_command(
    data: options.Data,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Output folder (default results/siren-<time>/).")] = None,
    sequence: options.Sequence = "00",
    config: options.Config = None,
    sets: options.Set = None,
    gt: options.GroundTruth = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Keep a finished training in --out, or continue its checkpoint.")
    ] = False,
    overwrite: options.Overwrite = False,
) -> None:
    """Fit SIREN (one sine MLP, SIREN's losses, no semantics) to the same points; mesh, score.

    Keyframes, replay points, batch size and the iteration budget come from the config
    (default cpu, as `map`); the network, sampling and losses are SIREN's.
    """
    from rich.console import Console

    from panomap.bench.siren import run_siren_baseline
    from panomap.eval.table import print_results
    from panomap.run import timestamped_dir

    cfg = options.resolve(config or "cpu", sets)
    out_dir = out if out is not None else timestamped_dir(Path("results"), "siren-")
    res = run_siren_baseline(data, cfg, out_dir, sequence, gt, resume=resume,
                             overwrite=overwrite or out is None)
    if "paper" in res:
        print_results({"siren": res}, "SIREN")
    Console().print(f"wrote {out_dir}")


def register(app: typer.Typer) -> None:
    app.add_typer(baseline_app, name="baseline")
