"""``panomap convert``: a SemanticKITTI sequence or scan folder to a ROS 2 bag, ROS 1 bag, MCAP."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options


def convert(
    src: Annotated[Path, typer.Argument(help="A SemanticKITTI root, a scan folder or a bag.")],
    out: Annotated[Path, typer.Argument(
        help="OUT.mcap, OUT.bag (ROS 1) or a new folder (ROS 2 bag).")],
    fmt: Annotated[str | None, typer.Option(
        "--format", help="ros2, ros1 or mcap (default: from OUT's suffix).")] = None,
    sequence: options.Sequence = "00",
    dataloader: options.Dataloader = None,
    max_scans: Annotated[int | None, typer.Option(
        "--max-scans", min=1, help="Convert only the first N scans.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Write the scans (points, intensity, labels) as PointCloud2 on /points, poses on /tf."""
    from rich.console import Console

    from panomap.io.convert import convert_to_recording

    path, n = convert_to_recording(src, out, fmt, sequence, dataloader, max_scans,
                                   progress=not quiet)
    Console().print(f"wrote {n} scans to {path}")


def register(app: typer.Typer) -> None:
    app.command("convert")(convert)
