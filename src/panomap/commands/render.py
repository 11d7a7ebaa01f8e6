"""``panomap render RUN``: a picture of a run's mesh (or its panoptic map) with legend and scale."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options


def render_command(
    run_dir: options.RunDir,
    panoptic: Annotated[bool, typer.Option(
        "--panoptic", help="Render mesh/panoptic.ply (the completed cars) instead of scene.ply.")
    ] = False,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="PNG to write (default RUN/render_scene.png or "
        "RUN/render_panoptic.png).")] = None,
    title: Annotated[str, typer.Option("--title", help="Title above the views.")] = "",
) -> None:
    """Draw the run's mesh from above (with a scale bar) and obliquely, with a class legend."""
    from rich.console import Console

    from panomap.run import Run

    con = Console()
    with con.status("rendering"):
        png = Run.open(run_dir).render(panoptic=panoptic, out=out, title=title)
    con.print(f"wrote {png}")


def register(app: typer.Typer) -> None:
    app.command("render")(render_command)
