"""``panomap prior train``, ``panomap instances`` and ``panomap eval-instances``.

Heavy imports (torch, Open3D, trimesh) happen inside the commands so ``panomap --help`` stays fast.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from panomap.errors import ConfigError

console = Console()
prior_app = typer.Typer(help="Train the category prior for instance completion.",
                        no_args_is_help=True)


def _default_cache(cars: str) -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "panomap" / "sdf"
    return base / ("synthetic" if cars == "synthetic" else Path(cars).resolve().name)


@prior_app.command("train")
def prior_train(
    cars: Annotated[str, typer.Option(help="'synthetic' or a ShapeNetCore car folder.")] = (
        "synthetic"),
    out: Annotated[Path, typer.Option(help="Where to write the prior.")] = Path("priors/car.pt"),
    resume: Annotated[bool, typer.Option(help="Continue from OUT's .resume.pt file.")] = False,
    shapes: Annotated[int, typer.Option(min=1, help="Number of training shapes.")] = 300,
    samples: Annotated[int, typer.Option(min=1000, help="Cached SDF samples per shape.")] = 50_000,
    epochs: Annotated[int, typer.Option(min=1)] = 400,
    latent_dim: Annotated[int, typer.Option(min=1)] = 64,
    hidden_dim: Annotated[int, typer.Option(min=8)] = 128,
    layers: Annotated[int, typer.Option(min=2, help="Hidden layers (skip half-way).")] = 6,
    points_per_shape: Annotated[int, typer.Option(min=64, help="Samples per shape per step.")] = (
        1024),
    shapes_per_batch: Annotated[int, typer.Option(min=1)] = 8,
    time_limit_min: Annotated[float | None, typer.Option(
        help="Train at most this long (checkpointed; the learning rate decays over it).")] = None,
    cache: Annotated[Path | None, typer.Option(
        help="SDF sample cache folder (default ~/.cache/panomap/sdf/<cars>).")] = None,
    threads: Annotated[int | None, typer.Option(min=1, help="torch CPU threads.")] = None,
    seed: int = 0,
) -> None:
    """Sample SDFs of the training cars (cached) and train the DeepSDF-style prior."""
    import torch

    from panomap.instance.prior import PriorArch
    from panomap.instance.sdf_samples import build_cache, load_cache
    from panomap.instance.shapes import training_shapes
    from panomap.instance.train_prior import PriorTraining, train_prior

    if threads:
        torch.set_num_threads(threads)
    cache = cache or _default_cache(cars)
    began = time.monotonic()
    paths = build_cache(training_shapes(cars, shapes), cache, samples)
    if len(paths) < 2:
        raise ConfigError(f"{cars}: gave {len(paths)} shape(s); the prior needs at least two.")
    data = load_cache(paths)
    cfg = PriorTraining(
        epochs=epochs, shapes_per_batch=shapes_per_batch, points_per_shape=points_per_shape,
        seed=seed, time_limit_s=None if time_limit_min is None else 60.0 * time_limit_min,
        arch=PriorArch(latent_dim=latent_dim, hidden_dim=hidden_dim, num_layers=layers),
    )
    prior = train_prior(data, [p.stem for p in paths], out, cfg, resume=resume)
    hist = prior.info["loss_history"]
    table = Table(title="category prior")
    for key, value in [
        ("shapes", len(paths)), ("epochs done", prior.info["epochs_done"]),
        ("final clamped L1 (unit cube)", f"{hist[-1]:.5f}"),
        ("parameters", sum(p.numel() for p in prior.decoder.parameters())),
        ("file size", f"{out.stat().st_size / 1e6:.2f} MB"),
        ("wall time", f"{time.monotonic() - began:.0f} s"), ("written", str(out)),
    ]:
        table.add_row(key, str(value))
    console.print(table)


def instances(
    run: Annotated[Path, typer.Argument(help="A run folder (uses RUN/mesh/scene.ply).")],
    data: Annotated[Path, typer.Option(help="The labelled sequence the run was built from.")],
    sequence: str = "00",
    config: Annotated[str | None, typer.Option(help="Config (default RUN/config.yaml).")] = None,
    prior: Annotated[Path | None, typer.Option(help="Prior file (default instance.prior_path).")]
    = None,
    detections: Annotated[Path | None, typer.Option(
        help="Boxes in KITTI tracking format instead of label instances.")] = None,
    threads: Annotated[int | None, typer.Option(min=1, help="torch CPU threads.")] = None,
) -> None:
    """Complete every parked car with the category prior and write the panoptic map."""
    import torch

    from panomap.commands.meshing import run_config
    from panomap.config import load_config
    from panomap.instance.pipeline import run_instances
    from panomap.io import open_dataset

    if threads:
        torch.set_num_threads(threads)
    cfg = load_config(config) if config is not None else run_config(run)
    if prior is not None:
        cfg.instance.prior_path = str(prior)
    dataset = open_dataset(data, sequence=sequence)
    if detections is None and dataset.num_labelled() == 0:
        raise ConfigError(f"{data}: has no labels to take car instances from; pass --detections.")
    cars = None
    if detections is not None:
        from panomap.instance.detections import observations_from_detections, read_detections

        tr = getattr(dataset, "tr_cam_from_velo", None)
        if tr is None:
            raise ConfigError(f"{data}: has no calib.txt Tr, which KITTI detections need.")
        cars = observations_from_detections(dataset, read_detections(detections, tr))
    began = time.monotonic()
    summary = run_instances(run, dataset, cfg.instance, cfg.sampling.keyframe_every, cars=cars)
    table = Table(title=f"instances ({time.monotonic() - began:.0f} s)")
    for col in ("id", "points", "length m", "flipped", "fit loss"):
        table.add_column(col, justify="right")
    for r in summary.completed:
        table.add_row(str(r["instance_id"]), str(r["num_points"]), f"{r['size_m'][0]:.2f}",
                      "yes" if r["flipped"] else "no", f"{r['fit_loss']:.4f}")
    console.print(table)
    console.print(f"completed {len(summary.completed)} cars; skipped "
                  f"{len(summary.skipped_sparse)} with < {cfg.instance.min_points} points; "
                  f"{len(summary.failed)} failed; scene mesh "
                  f"{'merged' if summary.scene_mesh_used else 'not found (cars only)'}; "
                  f"wrote {summary.panoptic_path}")


def eval_instances(
    run: Annotated[Path, typer.Argument(help="A run folder after 'panomap instances'.")],
    gt: Annotated[Path, typer.Option(help="DATA/ground_truth with instances.json.")],
    methods: Annotated[str, typer.Option(help="Comma list: prior,poisson,bpa,siren,scene.")] =
    "prior,poisson,bpa,siren,scene",
    num_points: Annotated[int, typer.Option(min=100, help="Points sampled per mesh.")] = 20_000,
    siren_steps: Annotated[int, typer.Option(min=1)] = 500,
    render: Annotated[bool, typer.Option(help="Write RUN/instances/compare/<id>.png.")] = False,
    threads: Annotated[int | None, typer.Option(min=1, help="torch CPU threads.")] = None,
) -> None:
    """CD (both) and F@0.05/0.1 m of every method against the true car meshes."""
    import torch

    from panomap.instance.evaluate import EvalSettings, evaluate_run, summary_rows

    if threads:
        torch.set_num_threads(threads)
    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    settings = EvalSettings(methods=tuple(chosen), num_points=num_points, siren_steps=siren_steps,
                            render=render)
    report = evaluate_run(run, gt, settings)
    table = Table(title=f"instance completion vs true car meshes ({report['num_cars']} cars)")
    for col in ("method", "CD sq m^2", "CD L1 m", "F@0.05", "F@0.1", "cars"):
        table.add_column(col, justify="right")
    for row in summary_rows(report):
        table.add_row(*row)
    console.print(table)
    console.print(f"wrote {run / 'instances' / 'eval.json'}")


def register(app: typer.Typer) -> None:
    """Add the prior group and the instance commands."""
    app.add_typer(prior_app, name="prior")
    app.command("instances")(instances)
    app.command("eval-instances")(eval_instances)
