"""``panomap map``: train the continual scene model from a LiDAR sequence into a run folder."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer


def map_command(
    data: Annotated[Path, typer.Argument(help="A SemanticKITTI root or a folder of scans.")],
    sequence: Annotated[str, typer.Option("--sequence", "-s", help="Sequence to map.")] = "00",
    config: Annotated[
        str | None, typer.Option("--config", "-c", help="A preset name (cpu, paper) or YAML path.")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Run folder (default results/<time>/).")
    ] = None,
    resume: Annotated[
        Path | None, typer.Option("--resume", help="Continue the run in this folder.")
    ] = None,
    device: Annotated[
        str | None, typer.Option("--device", help="auto, cpu or cuda (default: the config's).")
    ] = None,
    dataloader: Annotated[
        str | None, typer.Option("--dataloader", "-d", help="Force a format.")
    ] = None,
    max_scans: Annotated[
        int | None, typer.Option("--max-scans", min=1, help="Map only the first N scans.")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Train the continual SDF + semantic scene model from a LiDAR sequence into a run folder.

    The run folder gets config.yaml, checkpoint.pt (resumable with --resume) and scene_model.pt
    (for panomap.scene.SceneMap.load).
    """
    from panomap.config import load_config
    from panomap.device import pick_device
    from panomap.errors import ConfigError
    from panomap.io import open_dataset
    from panomap.io.atomic import atomic_write_text
    from panomap.runs import new_run_dir, write_resolved_config
    from panomap.scene.checkpoint import CHECKPOINT_NAME
    from panomap.scene.trainer import Trainer

    if resume is not None:
        if config is not None or out is not None or max_scans is not None:
            raise ConfigError("--resume continues a run with its own config.yaml and folder; "
                              "drop --config, --out and --max-scans.")
        cfg = load_config(resume / "config.yaml")
        run_dir = resume
    else:
        cfg = load_config(config or "cpu")
        if max_scans is not None:
            cfg.data.max_scans = max_scans
        run_dir = new_run_dir(out)
        write_resolved_config(run_dir, cfg)
    dev = pick_device(device or cfg.train.device)
    dataset = open_dataset(data, sequence=sequence, dataloader=dataloader)
    trainer = Trainer(cfg, dataset, run_dir, dev)
    if resume is not None:
        trainer.load_checkpoint(resume / CHECKPOINT_NAME)
    t0 = time.perf_counter()
    summary = trainer.run(progress=not quiet)
    summary["wall_s"] = time.perf_counter() - t0
    summary["device"] = str(dev)
    atomic_write_text(run_dir / "map_summary.json", json.dumps(summary, indent=2, default=float))
    _print_summary(run_dir, summary)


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
        ("model (fp32)", f"{s['model_bytes']:,} bytes ({s['model_bytes'] / 1e6:.2f} MB)"),
        ("metres per unit", f"{s['half_extent_m']:.1f}"),
        ("last loss terms", " ".join(f"{k}={v:.3g}" for k, v in s["loss_terms"].items())),
    ]
    for k, v in rows:
        table.add_row(k, v)
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.command("map")(map_command)
