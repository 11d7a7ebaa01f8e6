"""The tiled branch of ``panomap map`` (``--tiles``, ``--workers``, ``--ray-address``,
``--storage``): option checks and the summary table; the work is :meth:`panomap.Run.train_tiles`.
"""

from __future__ import annotations

from pathlib import Path

from panomap.config import Config, with_overrides
from panomap.errors import ConfigError


def check_tile_options(tiled: bool, workers: int | None, ray_address: str | None,
                       storage: Path | None) -> None:
    if not tiled and (workers is not None or ray_address is not None or storage is not None):
        raise ConfigError("--workers, --ray-address and --storage train tiles: add --tiles SIZE_M.")
    if ray_address is not None and workers is None:
        raise ConfigError("--ray-address joins a Ray cluster for --workers N: give --workers too.")
    if workers is not None:
        from panomap.tiles.ray_runner import import_ray

        import_ray()  # the one sentence naming the extra, before any work


def map_tiles(data: Path, sequence: str, dataloader: str | None, cfg: Config | None,
              out: Path | None, resume: bool, overwrite: bool, max_scans: int | None,
              device: str | None, workers: int | None, ray_address: str | None,
              storage: Path | None, quiet: bool) -> None:
    from panomap.device import pick_device
    from panomap.run import Run

    if resume:
        run = Run.open(out)
        if max_scans is not None:  # the drive grew: map its scans up to the new count
            run.write_config(with_overrides(run.config, "--max-scans",
                                            data={"max_scans": max_scans}))
    else:
        run = Run.create(out, cfg, data, sequence, dataloader, overwrite=overwrite)
    dev = str(pick_device(device or run.config.train.device))
    summary = run.train_tiles(data, sequence, dataloader, dev, resume=resume, workers=workers,
                              ray_address=ray_address, storage=storage, progress=not quiet)
    print_tiled_summary(run.root, summary, dev)


def print_tiled_summary(run_dir: Path, s: dict, device: str) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"panomap map (tiled): {run_dir}", show_header=False)
    table.add_column("what", style="bold")
    table.add_column("value")
    rows = [
        ("device", device),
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
