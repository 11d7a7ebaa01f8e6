"""``panomap map``: train the continual scene model from a LiDAR sequence into a run folder."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options, recording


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
    odometry: Annotated[str | None, typer.Option(
        "--odometry", help="kiss-icp: estimate the poses from the scans (written to "
        "RUN/poses_kitti.txt and poses_tum.txt), for scans without poses.")] = None,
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
    (resumable with --resume) and scene_model.safetensors (for panomap.scene.SceneMap.load).
    Without --config the cpu preset is used (`panomap config dump` shows it). With --tiles it
    gets tiles.json and one model per tile instead; --resume on a tiled run also maps the scans
    that arrived since (a larger --max-scans, or more scans in the data). One process at a time
    writes a run folder (RUN/.panomap.lock).
    """
    from panomap.commands.tiling import check_tile_options, tiled_config
    from panomap.errors import ConfigError
    from panomap.io import open_dataset
    from panomap.run import Run
    from panomap.run.refusal import locked_run_folder

    if resume and out is None:
        raise ConfigError("--resume continues the run in --out; name it with --out RUN.")
    # A tiled run killed before its first index write has only its config to say so.
    tiled_resume = resume and (Run(out).tiles_index.is_file() or (
        Run(out).config_path.is_file() and Run(out).config.tiles.size_m is not None))
    if resume and (config is not None or sets or overwrite or tiles is not None
                   or overlap_m is not None or storage is not None
                   or (max_scans is not None and not tiled_resume)):
        raise ConfigError("--resume continues a run with its own config.yaml; drop --config, "
                          "--set, --max-scans, --tiles, --overlap-m, --storage and --overwrite.")
    cfg = None if resume else tiled_config(options.resolve(config, sets), tiles, overlap_m)
    reader = recording.options(topic, base_frame, sensor_frame, odom_topic)
    tiled = tiled_resume or (cfg is not None and cfg.tiles.size_m is not None)
    check_tile_options(tiled, workers, ray_address, storage)
    if tiled:
        from panomap.commands.tiling import map_tiles

        if odometry is not None or any(v is not None for v in reader.values()):
            raise ConfigError("--tiles maps posed SemanticKITTI or folder data (every tile reads "
                              "its own scans); drop --odometry and the recording options.")
        map_tiles(data, sequence, dataloader, cfg, out, resume, overwrite, max_scans, device,
                  workers, ray_address, storage, quiet)
        return
    if resume and odometry is None:
        odometry = Run(out).odometry  # a run mapped on estimated poses resumes on them
    if odometry is None:
        dataset = open_dataset(data, sequence=sequence, dataloader=dataloader, **reader)
    # The lock is taken before --overwrite clears anything (a timestamped folder is new).
    lock = locked_run_folder(out) if out is not None else contextlib.nullcontext()
    with lock:
        if cfg is None:
            run = Run.open(out)
            if not run.config_path.is_file():
                raise ConfigError(f"{run.config_path}: does not exist, so there is no run to "
                                  "resume.")
            run.record_data(data, sequence, dataloader, reader, odometry)
        else:
            if max_scans is not None:
                cfg.data.max_scans = max_scans
            run = Run.create(out, cfg, data, sequence, dataloader, overwrite=overwrite,
                             data_options=reader, poses=odometry or "data")
        if odometry is not None:
            from panomap.odometry.run import odometry_dataset

            dataset = odometry_dataset(run.root, data, run.config, odometry, sequence, dataloader,
                                       reader, progress=not quiet, reuse=resume)
        live = None
        if view:
            from panomap.viz.viewer.live import keep_serving, start_live_view

            live = start_live_view(run.config, f"panomap map: {run.root.resolve().name} (live)",
                                   view_every, host, port)
        summary = run.train(dataset, device=device, resume=resume, force=force,
                            progress=not quiet, callbacks=(live,) if live else ())
        if live is not None:
            summary["viewer"] = live.summary()
            run.write_json(run.map_summary, summary)
    if summary.get("already_complete"):
        from rich.console import Console

        Console().print(f"{run.root}: already complete (every keyframe and the final pass); "
                        "nothing to resume. Pass --force to train it again from its "
                        "checkpoint.", highlight=False)
    _print_summary(run.root, summary)
    if live is not None:
        keep_serving(live)


def _print_summary(run_dir: Path, s: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"panomap map: {run_dir}", show_header=False)
    table.add_column("what", style="bold")
    table.add_column("value")
    rows = [
        ("device", s["device"]),
        ("keyframes", f"{s['keyframes']}"),
        ("iterations", f"{s['iterations']}"),
        ("training time", f"{s['train_s']:.1f} s"),
        ("wall time (this session)", f"{s['wall_s']:.1f} s"),
        ("throughput", f"{s['points_per_s']:,.0f} points/s"),
        ("points dropped outside bounds", f"{s['dropped_out_of_bounds']:,}"),
        ("dynamic / outlier points removed", f"{s['removed_dynamic']:,}"),
        ("replay memory", f"{s['replay_points']:,} points, {s['replay_bytes'] / 1e6:.1f} MB"),
        ("model weights (as saved)", f"{s['model_bytes'] / 1e6:.2f} MB"),
        ("query map (weights + mesher points)", f"{s['query_map_bytes'] / 1e6:.2f} MB"),
        ("mapping state (+ replay, optimiser)", f"{s['mapping_state_bytes'] / 1e6:.2f} MB"),
        ("metres per unit", f"{s['half_extent_m']:.1f}"),
        *([("live view", "{refreshes} refreshes, {viewer_s:.1f} s = {share:.1%} of training "
                             "time".format(**s["viewer"]))] if "viewer" in s else []),
        ("last loss terms", " ".join(f"{k}={v:.3g}" for k, v in s["loss_terms"].items())),
    ]
    for k, v in rows:
        table.add_row(k, v)
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.command("map")(map_command)
