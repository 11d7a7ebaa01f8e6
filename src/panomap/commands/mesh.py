"""``panomap mesh RUN``: the semantic mesh of a trained scene map, written to RUN/mesh/scene.ply."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table


def run_config(run_dir: Path):
    """RUN/config.yaml if the run has one, else the defaults."""
    from panomap.config import Config, load_config

    path = Path(run_dir) / "config.yaml"
    return load_config(path) if path.is_file() else Config()


def check_run(run_dir: Path) -> None:
    from panomap.errors import DataError

    if not (Path(run_dir) / "scene_model.pt").is_file():
        raise DataError(f"{run_dir}: has no scene_model.pt; train it first with `panomap map`.")


def mesh_run(run_dir: Path, mesh_cfg, progress: bool = True):
    """Load the run's SceneMap and write RUN/mesh/scene.ply; returns the SceneMesh."""
    from panomap.mesh.scene_mesh import mesh_scene
    from panomap.scene import SceneMap

    check_run(run_dir)
    scene = SceneMap.load(run_dir)
    return mesh_scene(scene, mesh_cfg, Path(run_dir) / "mesh" / "scene.ply", progress=progress)


def mesh_summary(sm) -> Table:
    g = sm.grid
    table = Table(title=f"mesh {sm.path}")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for k, v in (
        ("vertices", f"{len(sm.mesh.vertices):,}"),
        ("triangles", f"{len(sm.mesh.faces):,}"),
        ("grid nodes (N_x+1, N_y+1, N_z+1)", f"{g.shape}"),
        ("N_x, N_z, Z_start (eqs. 16-17)", f"{g.n_x}, {g.n_z}, {g.z_start}"),
        ("SDF queries", f"{sm.mesh.num_queries:,} ({sm.mesh.num_queries / g.num_nodes:.1%})"),
        ("time (s)", f"{sm.seconds:.1f}"),
        ("file size (MB)", f"{sm.file_bytes / 1e6:.2f}"),
    ):
        table.add_row(k, v)
    return table


def mesh(
    run_dir: Annotated[Path, typer.Argument(help="A run folder written by `panomap map`.")],
    resolution_m: Annotated[
        float | None, typer.Option("--resolution-m", help="Cell size (default: the run's).")
    ] = None,
    color_by: Annotated[
        str | None, typer.Option("--color-by", help="nearest (the paper's rule) or field.")
    ] = None,
    dense: Annotated[
        bool, typer.Option("--dense", help="Query every grid node (no coarse-to-fine).")
    ] = False,
) -> None:
    """Extract the semantic mesh (marching cubes on the paper's anisotropic grid)."""
    from panomap.config import with_overrides

    options: dict = {}
    if resolution_m is not None:
        options["resolution_m"] = resolution_m
    if color_by is not None:
        options["color_by"] = color_by
    if dense:
        options["coarse_to_fine"] = False
    mesh_cfg = with_overrides(run_config(run_dir), "mesh options", mesh=options).mesh
    Console().print(mesh_summary(mesh_run(run_dir, mesh_cfg)))


def register(app: typer.Typer) -> None:
    app.command("mesh")(mesh)
