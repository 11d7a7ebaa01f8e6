"""``panomap prior train``: the DeepSDF-style category prior for instance completion."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated

import typer

prior_app = typer.Typer(help="Train the category prior for instance completion.",
                        no_args_is_help=True)


def _default_cache(cars: str) -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "panomap" / "sdf"
    return base / ("synthetic" if cars == "synthetic" else Path(cars).resolve().name)


@prior_app.command("train")
def prior_train(
    out: Annotated[Path, typer.Option(
        "--out", "-o", help="Where to write the prior, e.g. my_car.pt (the shipped prior is "
        "never overwritten by default; use it with --set instance.prior_path=FILE).")],
    cars: Annotated[str, typer.Option(help="'synthetic' or a ShapeNetCore car folder.")] = (
        "synthetic"),
    resume: Annotated[bool, typer.Option(help="Continue from OUT's .resume.pt file.")] = False,
    shapes: Annotated[int, typer.Option(min=1, help="Number of training shapes.")] = 300,
    samples: Annotated[int, typer.Option(min=1000, help="Cached SDF samples per shape.")] = 50_000,
    epochs: Annotated[int, typer.Option(min=1, help="Passes over the shapes.")] = 400,
    latent_dim: Annotated[int, typer.Option(min=1, help="Size of a shape's latent code.")] = 64,
    hidden_dim: Annotated[int, typer.Option(min=8, help="Width of the decoder MLP.")] = 128,
    layers: Annotated[int, typer.Option(min=2, help="Hidden layers (skip half-way).")] = 6,
    points_per_shape: Annotated[int, typer.Option(min=64, help="Samples per shape per step.")] = (
        1024),
    shapes_per_batch: Annotated[int, typer.Option(min=1, help="Shapes in one step.")] = 8,
    time_limit_min: Annotated[float | None, typer.Option(
        help="Train at most this long (checkpointed; the learning rate decays over it).")] = None,
    cache: Annotated[Path | None, typer.Option(
        help="SDF sample cache folder (default ~/.cache/panomap/sdf/<cars>).")] = None,
    threads: Annotated[int | None, typer.Option(min=1, help="torch CPU threads.")] = None,
    seed: Annotated[int, typer.Option(help="Seeds the shapes, samples and training.")] = 0,
) -> None:
    """Sample SDFs of the training cars (cached) and train the DeepSDF-style prior."""
    import torch
    from rich.console import Console
    from rich.table import Table

    from panomap.errors import ConfigError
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
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.add_typer(prior_app, name="prior")
