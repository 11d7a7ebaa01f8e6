"""``panomap eval RUN``: score a run against the ground truth of the data it was made from."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options


def eval_command(
    run_dir: Annotated[Path, typer.Argument(help="A run folder with mesh/scene.ply.")],
    gt: Annotated[Path | None, typer.Option(
        "--gt", help="A ground_truth folder (default: DATA/ground_truth of the run's data).")
    ] = None,
    threshold_m: Annotated[
        float | None, typer.Option("--threshold-m", help="P/R/F threshold (default 0.5).")
    ] = None,
    config: options.Config = None,
    sets: options.Set = None,
    device: options.Device = None,
) -> None:
    """Evaluate a run: Chamfer, P/R/F (paper, PRBonn and surface protocols), mIoU, map memory.

    Protocol surface scores precision against the exact ground-truth mesh (a simulated city's
    ground_truth/mesh.ply); without one it is skipped with a note.
    """
    from rich.console import Console

    from panomap.config import with_overrides
    from panomap.eval.table import print_results
    from panomap.run import Run

    run = Run.open(run_dir)
    cfg = options.resolve(config, sets, run.config)
    if threshold_m is not None:  # validated: a copy with update= would take -1 m
        cfg = with_overrides(cfg, "--threshold-m", eval={"threshold_m": threshold_m})
    out = run.evaluate(gt, cfg.eval, device=device, progress=True)
    print_results({"panomap": out}, f"eval {run.root}")
    if "alignment" in out:
        Console().print(f"poses from {run.odometry}: the map was scored in the ground truth's "
                        f"frame after aligning its trajectory to the data's poses "
                        f"({out['alignment']['how']}; trajectory ATE "
                        f"{out['alignment']['trajectory_ate_rmse_m']:.3f} m).")
    from panomap.eval.scene import UNLABELLED

    if out["semantic"].get("label_source") == UNLABELLED:
        Console().print("geometry only: the map was built from unlabelled scans, so there is "
                        "no mIoU.")
    near = out["semantic_nearest_map_point"].get("miou")
    if near is not None:
        Console().print(f"mIoU by the nearest labelled map point instead of the head: "
                        f"{100 * near:.2f} %")
    Console().print(f"wrote {run.metrics}")


def register(app: typer.Typer) -> None:
    app.command("eval")(eval_command)
