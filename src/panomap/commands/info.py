"""``panomap info PATH``: what a dataset holds (scans, labels, trajectory, classes)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from panomap.commands import options, recording


def info(
    path: Annotated[Path, typer.Argument(help="A SemanticKITTI root or a folder of scans.")],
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
) -> None:
    """Summarise a dataset: scans, points, labels, class histogram, trajectory and bounds.

    For a ROS bag or MCAP file, first its PointCloud2 topics and its pose sources.
    """
    import numpy as np
    from tqdm import tqdm

    from panomap.io import open_dataset
    from panomap.io.labels import raw_name
    from panomap.io.poses import trajectory_length_m

    ropts = recording.options(topic, base_frame, sensor_frame, odom_topic)
    if recording.is_recording(path, dataloader) and not recording.print_recording(path):
        return  # no cloud topic or no poses: the tables above say what there is
    ds = open_dataset(path, sequence=sequence, dataloader=dataloader, **ropts)
    # Each scan read is validated (NaN, labels) and adds to the bounds. A long sequence is sampled
    # evenly, so that `info` on a 4541-scan KITTI sequence does not read 9 GB.
    n = len(ds) if max_scans is None else min(len(ds), max_scans)
    indices = np.unique(np.linspace(0, n - 1, min(n, sample)).astype(int))
    counts, lo, hi, first_labelled = [], np.full(3, np.inf), np.full(3, -np.inf), None
    for i in tqdm(indices, desc="reading scans", unit="scan", leave=False):
        scan = ds[i]
        counts.append(len(scan))
        world = scan.points_world()
        lo, hi = np.minimum(lo, world.min(axis=0)), np.maximum(hi, world.max(axis=0))
        if first_labelled is None and scan.has_labels:
            first_labelled = scan
    poses = ds.poses
    table = Table(title=f"panomap info: {path}", show_header=False)
    table.add_column("what", style="bold")
    table.add_column("value")
    table.add_row("format", type(ds).name)
    table.add_row("scans", str(len(ds)))
    read = ("all scans" if len(indices) == len(ds) else
            f"{len(indices)} evenly spaced scans of the first {n}")
    table.add_row("scans read", read)
    table.add_row("mean points per scan", f"{np.mean(counts):,.0f}")
    table.add_row("labelled scans", str(ds.num_labelled()))
    table.add_row("trajectory length", f"{trajectory_length_m(poses):.3f} m")
    table.add_row("trajectory bounds", _bounds(poses[:, :3, 3].min(0), poses[:, :3, 3].max(0)))
    table.add_row("point bounds (world)", _bounds(lo, hi))
    console = Console()
    console.print(table)
    if first_labelled is None:
        console.print("no scan carries labels, so there is no class histogram.")
        return
    ids, n = np.unique(first_labelled.semantic, return_counts=True)
    hist = Table(title=f"classes in scan {first_labelled.index} ({first_labelled.path.name})")
    for col in ("raw id", "class", "points", "share"):
        hist.add_column(col, justify="left" if col == "class" else "right")
    for rid, cnt in zip(ids.tolist(), n.tolist(), strict=True):
        hist.add_row(str(rid), raw_name(rid), str(cnt), f"{100 * cnt / n.sum():.1f} %")
    distinct = np.unique(first_labelled.instance)
    hist.caption = f"{distinct.size} distinct instance ids ({int((distinct > 0).sum())} objects)"
    console.print(hist)


def _bounds(lo, hi) -> str:
    def vec(v) -> str:
        return "[" + ", ".join(f"{round(float(x), 2) + 0.0:.2f}" for x in v) + "]"  # no -0.00

    return f"{vec(lo)} .. {vec(hi)} m"


def register(app: typer.Typer) -> None:
    app.command("info")(info)
