"""``panomap eval-instances RUN``: the completed cars against the true car meshes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options


def eval_instances(
    run_dir: Annotated[Path, typer.Argument(help="A run folder after 'panomap instances'.")],
    gt: Annotated[Path | None, typer.Option(
        "--gt", help="DATA/ground_truth with instances.json (default: the run's data).")] = None,
    methods: Annotated[str, typer.Option(
        "--methods", help="Comma list: prior,poisson,bpa,siren,scene.")] = (
        "prior,poisson,bpa,siren,scene"),
    num_points: Annotated[int, typer.Option(
        "--num-points", min=100, help="Points sampled per mesh.")] = 20_000,
    siren_steps: Annotated[int, typer.Option(
        "--siren-steps", min=1, help="Adam steps of the SIREN baseline per car.")] = 500,
    render: Annotated[bool, typer.Option(
        "--render", help="Write RUN/instances/compare/<id>.png.")] = False,
    config: options.Config = None,
    sets: options.Set = None,
) -> None:
    """CD (both) and F@0.05/0.1 m of every method against the true car meshes."""
    from rich.console import Console
    from rich.table import Table

    from panomap.device import use_threads
    from panomap.instance.evaluate import EvalSettings, evaluate_run, summary_rows
    from panomap.run import Run
    from panomap.runlock import run_lock

    run = Run.open(run_dir)
    cfg = options.resolve(config, sets, run.config)
    use_threads(cfg.train.num_threads)
    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    settings = EvalSettings(methods=tuple(chosen), num_points=num_points, siren_steps=siren_steps,
                            render=render)
    with run_lock(run.root):  # it writes into RUN/instances, which `instances` replaces whole
        report = evaluate_run(run, run.ground_truth(gt), settings)
    table = Table(title=f"instance completion vs true car meshes ({report['num_cars']} cars)")
    for col in ("method", "CD sq m^2", "CD L1 m", "F@0.05", "F@0.1", "cars"):
        table.add_column(col, justify="right")
    for row in summary_rows(report):
        table.add_row(*row)
    con = Console()
    con.print(table)
    con.print(f"wrote {run.instances_dir / 'eval.json'}")


def register(app: typer.Typer) -> None:
    app.command("eval-instances")(eval_instances)
