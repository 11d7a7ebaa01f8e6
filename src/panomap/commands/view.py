"""``panomap view RUN``: the run's map in a browser page (or one offline HTML file)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer


def view(
    run_dir: Annotated[Path, typer.Argument(help="A run folder with mesh/scene.ply.")],
    port: Annotated[int, typer.Option("--port", "-p", help="TCP port; 0 = any free one.")] = 8080,
    host: Annotated[
        str, typer.Option("--host", help="Address to bind; 0.0.0.0 shows the page to others.")
    ] = "127.0.0.1",
    gt: Annotated[
        Path | None, typer.Option("--gt", help="DATA/ground_truth: adds the error layer.")
    ] = None,
    data: Annotated[
        Path | None, typer.Option("--data", help="The mapped data, for the trajectory "
                                  "(default: the data the run was made from).")
    ] = None,
    export: Annotated[
        Path | None, typer.Option("--export", help="Write one offline HTML file and exit.")
    ] = None,
    replay: Annotated[
        bool, typer.Option("--replay/--no-replay", help="Include the replay-memory points.")
    ] = True,
) -> None:
    """Show the semantic mesh, panoptic cars, trajectory and replay points in a browser."""
    from rich.console import Console

    from panomap.run.view import check_viewable, run_scene
    from panomap.viz.viewer.scene import ViewScene, base_meta
    from panomap.viz.viewer.server import ViewerServer, stop_on_sigterm

    con = Console()
    check_viewable(run_dir)
    if export is not None:
        from panomap.viz.viewer.export import export_html

        path = export_html(run_scene(run_dir, data, gt, replay), export)
        con.print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB); it opens offline.")
        return
    # Bind first, so that a bad or busy port is refused before the scene is read.
    server = ViewerServer(ViewScene(base_meta("panomap")), host, port)
    try:
        server.set_scene(run_scene(run_dir, data, gt, replay))
        s = server.scene
        con.print(f"panomap viewer: {server.url}  ({s.num_faces:,} triangles, "
                  f"{len(s.meta.get('cars', []))} cars; Ctrl-C stops)", highlight=False)
        sys.stdout.flush()
        with stop_on_sigterm():
            server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()


def register(app: typer.Typer) -> None:
    app.command("view")(view)
