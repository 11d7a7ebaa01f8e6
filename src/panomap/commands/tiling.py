"""The summary table of a tiled ``panomap map`` (``--tiles``); the work is
:meth:`panomap.Run.map`."""

from __future__ import annotations

from pathlib import Path


def print_tiled_summary(run_dir: Path, s: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"panomap map (tiled): {run_dir}", show_header=False)
    table.add_column("what", style="bold")
    table.add_column("value")
    rows = [
        ("device", s["device"]),
        ("workers", "one process" if not s["workers"] else f"{s['workers']} Ray workers"),
        ("tiles", f"{s['tiles']} ({s['tiles_trained']} trained now, "
                  f"{s['tiles_skipped_done']} already done)"),
        ("keyframes", f"{s['keyframes']} ({s['keyframes_new']} new), "
                      f"{s['tile_keyframes']} keyframe-tile pairs"),
        ("iterations (tiles trained now)", f"{s['iterations']:,}"),
        ("training time (sum over tiles)", f"{s['train_s']:.1f} s"),
        ("wall time (this session)", f"{s['wall_s']:.1f} s"),
        ("replay memory (tiles trained now)", f"{s['replay_points']:,} points, "
                                              f"{s['replay_bytes'] / 1e6:.1f} MB"),
    ]
    for k, v in rows:
        table.add_row(k, v)
    Console().print(table)
