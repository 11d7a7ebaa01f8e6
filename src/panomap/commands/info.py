"""``panomap info PATH``: what a dataset holds (sensor, scans, fields, poses, labels, classes)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from panomap.commands import options, recording


def info(
    path: Annotated[Path, typer.Argument(help="A dataset: a SemanticKITTI root, a folder of "
                                         "scans or a recording (bag, MCAP, pcap, OSF).")],
    sequence: options.Sequence = "00",
    dataloader: options.Dataloader = None,
    max_scans: Annotated[
        int | None, typer.Option("--max-scans", min=1, help="Look at the first N scans only "
                                 "(as in `map`; default all).")
    ] = None,
    sample: Annotated[
        int, typer.Option("--sample", min=1, help="Read at most this many of them, evenly "
                          "spaced, for the point statistics.")
    ] = 200,
    topic: recording.Topic = None,
    base_frame: recording.BaseFrame = None,
    sensor_frame: recording.SensorFrame = None,
    odom_topic: recording.OdomTopic = None,
    metadata: recording.Metadata = None,
    keep_partial_frames: recording.KeepPartialFrames = False,
) -> None:
    """Summarise a dataset: sensor, scans, points per scan, fields, time span, poses, labels.

    It reads the data with or without poses, and says what is missing and how to map anyway.
    For a ROS bag or MCAP file of point clouds, first its PointCloud2 topics and pose sources.
    """
    import numpy as np
    from tqdm import tqdm

    from panomap.config import DataConfig
    from panomap.io.dataset_info import describe_dataset
    from panomap.io.labels import raw_name
    from panomap.io.poses import trajectory_length_m

    ropts = recording.options(topic, base_frame, sensor_frame, odom_topic, metadata,
                              keep_partial_frames)
    if recording.is_recording(path, dataloader) and not recording.print_recording(path):
        return  # no cloud topic: the tables above list what there is and what panomap needs
    share = DataConfig().min_frame_rotation_share
    d = describe_dataset(
        path, sequence, dataloader, max_scans, sample,
        progress=lambda it: tqdm(it, desc="reading scans", unit="scan", leave=False),
        min_frame_rotation_share=share, **ropts)
    ds, counts = d.dataset, np.array(d.counts)
    table = Table(title=f"panomap info: {path}", show_header=False)
    table.add_column("what", style="bold")
    table.add_column("value")
    table.add_row("format", d.format)
    if d.sensor:
        table.add_row("sensor", d.sensor)
    table.add_row("scans", str(len(ds)))
    if d.all_partial:
        table.add_row("partial frames", f"all {len(ds)}: each covers less than {share:.0%} of a "
                      "rotation, so `map` refuses them unless given --keep-partial-frames")
    elif hasattr(ds, "dropped_frames"):
        table.add_row("partial frames dropped", f"{d.dropped_frames} (each covering less than "
                      f"{share:.0%} of a rotation; --keep-partial-frames keeps them)"
                      if d.dropped_frames else "none")
    n_read = len(d.indices)
    table.add_row("scans read", "all scans" if n_read == len(ds) else
                  f"{n_read} evenly spaced scans of the first {max_scans or len(ds)}")
    table.add_row("points per scan", f"{counts.mean():,.0f} mean, {counts.min():,} min, "
                  f"{counts.max():,} max")
    table.add_row("fields", ", ".join(d.fields))
    if d.time_span_s is not None:
        t0, t1 = d.time_span_s
        table.add_row("time span", f"{t1 - t0:.3f} s ({t0:.3f} .. {t1:.3f})")
    table.add_row("labelled scans", str(ds.num_labelled()))
    if d.poses is not None:
        table.add_row("trajectory length", f"{trajectory_length_m(d.poses):.3f} m")
        table.add_row("trajectory bounds", _bounds(d.poses[:, :3, 3].min(0),
                                                   d.poses[:, :3, 3].max(0)))
        table.add_row("point bounds (world)", _bounds(d.lo, d.hi))
    else:
        table.add_row("poses", f"none ({d.no_poses_because}): map it with `--odometry "
                      "kiss-icp`")
        table.add_row("point bounds (sensor)", _bounds(d.lo, d.hi))
    console = Console()
    console.print(table)
    first = d.first_labelled
    if first is None:
        console.print("no scan carries labels, so there is no class histogram.")
        return
    ids, n = np.unique(first.semantic, return_counts=True)
    hist = Table(title=f"classes in scan {first.index} ({first.path.name})")
    for col in ("raw id", "class", "points", "share"):
        hist.add_column(col, justify="left" if col == "class" else "right")
    for rid, cnt in zip(ids.tolist(), n.tolist(), strict=True):
        hist.add_row(str(rid), raw_name(rid), str(cnt), f"{100 * cnt / n.sum():.1f} %")
    distinct = np.unique(first.instance)
    hist.caption = f"{distinct.size} distinct instance ids ({int((distinct > 0).sum())} objects)"
    console.print(hist)


def _bounds(lo, hi) -> str:
    def vec(v) -> str:
        return "[" + ", ".join(f"{round(float(x), 2) + 0.0:.2f}" for x in v) + "]"  # no -0.00

    return f"{vec(lo)} .. {vec(hi)} m"


def register(app: typer.Typer) -> None:
    app.command("info")(info)
