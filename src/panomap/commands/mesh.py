"""``panomap mesh RUN``: the semantic mesh of a trained scene map, written to RUN/mesh/scene.ply."""

from __future__ import annotations

from typing import Annotated

import typer

from panomap.commands import options


def mesh(
    run_dir: options.RunDir,
    resolution_m: Annotated[
        float | None, typer.Option("--resolution-m", help="Cell size (default: the run's).")
    ] = None,
    color_by: Annotated[
        str | None, typer.Option("--color-by", help="nearest (the paper's rule) or field.")
    ] = None,
    dense: Annotated[
        bool, typer.Option("--dense", help="Query every grid node (no coarse-to-fine).")
    ] = False,
    config: options.Config = None,
    sets: options.Set = None,
    device: options.Device = None,
    quiet: options.Quiet = False,
) -> None:
    """Extract the semantic mesh (marching cubes on the paper's anisotropic grid)."""
    from rich.console import Console

    from panomap.mesh.scene_mesh import summary_table
    from panomap.run import Run

    run = Run.open(run_dir)
    cfg = options.resolve(config, sets, run.config, flags={
        "mesh.resolution_m": resolution_m, "mesh.color_by": color_by,
        "mesh.coarse_to_fine": False if dense else None})
    Console().print(summary_table(run.mesh(cfg.mesh, device=device, progress=not quiet)))


def register(app: typer.Typer) -> None:
    app.command("mesh")(mesh)
