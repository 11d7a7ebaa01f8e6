"""``panomap instances RUN``: complete the parked cars with the prior, write the panoptic map."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options


def instances(
    run_dir: Annotated[Path, typer.Argument(help="A run folder (uses RUN/mesh/scene.ply).")],
    data: Annotated[Path | None, typer.Option(
        "--data", help="The labelled sequence (default: the data the run was made from).")
    ] = None,
    prior: Annotated[Path | None, typer.Option(
        "--prior", help="Prior file (default: the config's instance.prior_path).")] = None,
    detections: Annotated[Path | None, typer.Option(
        "--detections", help="Boxes in KITTI tracking format instead of label instances.")
    ] = None,
    config: options.Config = None,
    sets: options.Set = None,
    device: options.Device = None,
    quiet: options.Quiet = False,
) -> None:
    """Complete every parked car with the category prior and write the panoptic map.

    Runs with the run's train.num_threads (change it with --set train.num_threads=N) and on its
    train.device.
    """
    import time

    from rich.console import Console
    from rich.table import Table

    from panomap.config import with_overrides
    from panomap.errors import ConfigError
    from panomap.run import Run

    run = Run.open(run_dir)
    cfg = options.resolve(config, sets, run.config)
    if prior is not None:
        cfg = with_overrides(cfg, "--prior", instance={"prior_path": str(prior)})
    dataset = run.dataset(data)
    if detections is None and dataset.num_labelled() == 0:
        raise ConfigError(f"{dataset.root}: has no labels to take car instances from; pass "
                          "--detections.")
    cars = None
    if detections is not None:
        from panomap.instance.detections import observations_from_detections, read_detections

        tr = getattr(dataset, "tr_cam_from_velo", None)
        if tr is None:
            raise ConfigError(f"{dataset.root}: has no calib.txt Tr, which KITTI detections need.")
        cars = observations_from_detections(dataset, read_detections(detections, tr))
    began = time.monotonic()
    summary = run.complete_instances(dataset, cfg, cars=cars, device=device,
                                     progress=not quiet)
    table = Table(title=f"instances ({time.monotonic() - began:.0f} s)")
    for col in ("id", "points", "length m", "flipped", "fit loss", "residual m", "map has",
                "fit CPU s"):
        table.add_column(col, justify="right")
    for r in summary.completed:
        table.add_row(str(r["instance_id"]), str(r["num_points"]), f"{r['size_m'][0]:.2f}",
                      "yes" if r["flipped"] else "no", f"{r['fit_loss']:.4f}",
                      f"{r['residual_m']:.3f}", r["completion"],
                      f"{summary.fit_cpu_s.get(r['instance_id'], float('nan')):.1f}")
    con = Console()
    con.print(table)
    con.print(f"completed {len(summary.completed)} cars; skipped "
              f"{len(summary.skipped_sparse)} with < {cfg.instance.min_points} points; "
              f"{len(summary.failed)} failed; "
              f"{sum(summary.fit_cpu_s.values()):.1f} CPU s of fitting; scene mesh "
              f"{'merged' if summary.scene_mesh_used else 'not found (cars only)'}; "
              f"wrote {summary.panoptic_path}")


def register(app: typer.Typer) -> None:
    app.command("instances")(instances)
