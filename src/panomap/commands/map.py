"""``panomap map``: train the continual scene model from a LiDAR sequence into a run folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options, recording
from panomap.commands.tiling import print_tiled_summary


def map_command(
    data: options.Data,
    sequence: options.Sequence = "00",
    config: options.Config = None,
    sets: options.Set = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Run folder (default results/<time>/).")
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the run in --out from its checkpoint.")
    ] = False,
    overwrite: options.Overwrite = False,
    device: options.Device = None,
    dataloader: options.Dataloader = None,
    max_scans: Annotated[
        int | None, typer.Option("--max-scans", min=1, help="Map only the first N scans.")
    ] = None,
    quiet: options.Quiet = False,
    topic: recording.Topic = None,
    base_frame: recording.BaseFrame = None,
    sensor_frame: recording.SensorFrame = None,
    odom_topic: recording.OdomTopic = None,
    metadata: recording.Metadata = None,
    keep_partial_frames: recording.KeepPartialFrames = False,
    odometry: Annotated[str | None, typer.Option(
        "--odometry", help="kiss-icp: estimate the poses from the scans, then refine them "
        "against the map (RUN/poses_kitti.txt, poses_tum.txt, odometry_quality.json), for scans "
        "without poses.")] = None,
    view: Annotated[
        bool, typer.Option("--view", help="Show the map growing in a browser while it trains.")
    ] = False,
    view_every: Annotated[
        int, typer.Option("--view-every", min=1, help="Re-mesh for the view every N keyframes.")
    ] = 5,
    port: Annotated[int, typer.Option("--port", help="The view's port; 0 = any free.")] = 8080,
    host: Annotated[str, typer.Option("--host", help="The view's bind address.")] = "127.0.0.1",
    tiles: Annotated[
        float | None, typer.Option("--tiles", help="Split the drive into xy tiles of SIZE_M, "
                                   "one model each.")
    ] = None,
    overlap_m: Annotated[
        float | None, typer.Option("--overlap-m", help="Tiles train this far past their border "
                                   "(default 10).")
    ] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", min=1, help="Train tiles as Ray tasks, N at a "
                                 "time (needs panomap[ray]).")
    ] = None,
    ray_address: Annotated[
        str | None, typer.Option("--ray-address", help="Join this Ray cluster (with --workers).")
    ] = None,
    storage: Annotated[
        Path | None, typer.Option("--storage", help="Tile folders go here (default RUN/tiles).")
    ] = None,
    force: Annotated[bool, typer.Option(
        "--force", help="With --resume: continue even if config.yaml changed since the checkpoint."
    )] = False,
) -> None:
    """Train the continual SDF + semantic scene model from a LiDAR sequence into a run folder.

    The run folder gets config.yaml, run.json (the data path), checkpoint.safetensors
    (resumable with --resume) and scene_model.safetensors (for panomap.tiles.load_map).
    Without --config the cpu preset is used (`panomap config dump` shows it). With --tiles it
    gets tiles.json and one model per tile instead; --resume on a tiled run also maps the scans
    that arrived since (a larger --max-scans, or more scans in the data). One process at a time
    writes a run folder (RUN/.panomap.lock).
    """
    from panomap.run import Run

    live = []

    def live_view(run: Run) -> list:  # the live page needs the run's config and name
        from panomap.viz.viewer.live import start_live_view

        live.append(start_live_view(run.config, f"panomap map: {run.root.resolve().name} "
                                    "(live)", view_every, host, port))
        return live

    flags = {"tiles.size_m": tiles, "tiles.overlap_m": overlap_m}
    given = config is not None or sets or any(v is not None for v in flags.values())
    run, summary = Run.map(
        data, out, options.resolve(config, sets, flags=flags) if given else None,
        sequence=sequence, dataloader=dataloader, resume=resume, overwrite=overwrite,
        reader=recording.options(topic, base_frame, sensor_frame, odom_topic, metadata,
                                 keep_partial_frames), force=force,
        max_scans=max_scans, odometry=odometry, device=device, workers=workers,
        ray_address=ray_address, storage=storage, progress=not quiet,
        callbacks=live_view if view else ())
    if "tiles" in summary:
        print_tiled_summary(run.root, summary)
    else:
        _print_summary(run.root, summary)
    for page in live:
        from panomap.viz.viewer.live import keep_serving

        keep_serving(page)


def _print_summary(run_dir: Path, s: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    if s.get("already_complete"):
        Console().print(f"{run_dir}: already complete (every keyframe and the final pass); "
                        "nothing to resume. Pass --force to train it again from its "
                        "checkpoint.", highlight=False)
    table = Table(title=f"panomap map: {run_dir}", show_header=False)
    table.add_column("what", style="bold")
    table.add_column("value")
    rows = [
        ("device", f"{s['device']}, {s.get('threads', '?')} CPU thread(s)"),
        ("keyframes", f"{s['keyframes']}"),
        ("iterations", f"{s['iterations']}"),
        ("training time", f"{s['train_s']:.1f} s"),
        ("wall time (this session)", f"{s['wall_s']:.1f} s"),
        ("throughput", f"{s['points_per_s']:,.0f} points/s "
                       f"({s.get('surface_points_per_s', 0):,.0f} surface points/s)"),
        *([("partial frames dropped", "none: kept (--keep-partial-frames)"
            if s.get("partial_frames_kept") else f"{s['partial_frames_dropped']} "
            "(--keep-partial-frames keeps them)")] if "partial_frames_dropped" in s else []),
        ("points dropped outside bounds", f"{s['dropped_out_of_bounds']:,}"),
        ("dynamic / outlier points removed", f"{s['removed_dynamic']:,}"),
        *([("moving points removed (free-space test)",
            f"{s['removed_moving_free_space']:,}")] if "removed_moving_free_space" in s else []),
        ("replay memory", f"{s['replay_points']:,} points, {s['replay_bytes'] / 1e6:.1f} MB"),
        ("model weights (as saved)", f"{s['model_bytes'] / 1e6:.2f} MB"),
        ("query map (weights + mesher points)", f"{s['query_map_bytes'] / 1e6:.2f} MB"),
        ("mapping state (+ replay, optimiser)", f"{s['mapping_state_bytes'] / 1e6:.2f} MB"),
        ("metres per unit", f"{s['half_extent_m']:.1f}"),
        *([("live view", "{refreshes} refreshes, {viewer_s:.1f} s = {share:.1%} of training "
                             "time".format(**s["viewer"]))] if "viewer" in s else []),
        ("last loss terms", " ".join(f"{k}={v:.3g}" for k, v in s["loss_terms"].items())),
        *_odometry_rows(s.get("odometry")),
        *([("what this run lacks", "; ".join(s["lacks"]))] if s.get("lacks") else []),
    ]
    for k, v in rows:
        table.add_row(k, v)
    Console().print(table)


def _odometry_rows(odo: dict | None) -> list[tuple[str, str]]:
    """The estimated poses' lines: travel and residual, the error against a reference
    trajectory when the data have one, and the warnings naming scans (RUN/odometry_quality.json
    holds every one)."""
    if odo is None:
        return []
    from panomap.run.notes import MAX_LISTED_WARNINGS

    res = odo.get("residual_median_m")
    rows = [("poses", f"{odo['method']}: {odo['scans']} scans, {odo['travel_m']:.2f} m travelled"
                      + (f", median residual {res:.3f} m" if res is not None else ""))]
    if odo.get("ate_rmse_m") is not None:
        rows.append(("pose error vs the data's poses",
                     f"ATE {odo['ate_rmse_m']:.3f} m (SE(3)-aligned), RPE "
                     f"{odo['rpe_translation_rmse_m']:.3f} m / "
                     f"{odo['rpe_rotation_rmse_deg']:.3f} deg per scan"))
    warned = odo.get("warnings", [])
    shown = warned[:MAX_LISTED_WARNINGS]
    more = f" (+{len(warned) - len(shown)} more)" if len(warned) > len(shown) else ""
    rows.append(("odometry warnings", "\n".join(shown) + more if warned else "none"))
    return rows


def register(app: typer.Typer) -> None:
    app.command("map")(map_command)
