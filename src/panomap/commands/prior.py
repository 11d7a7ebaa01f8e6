"""``panomap prior train``: the DeepSDF-style category prior for instance completion."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options

prior_app = typer.Typer(help="Train the category prior for instance completion.",
                        no_args_is_help=True)


def _default_cache(cars: str) -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "panomap" / "sdf"
    if cars == "synthetic":  # the family's version: samples of older shapes are not reused
        from panomap.sim.cars import FAMILY_VERSION

        return base / f"synthetic-v{FAMILY_VERSION}"
    return base / Path(cars).resolve().name


@prior_app.command("train")
def prior_train(
    out: Annotated[Path, typer.Option(
        "--out", "-o", help="Where to write the prior, e.g. my_car.safetensors (use it with --set "
        "instance.prior_path=FILE; the shipped prior is never written over by default).")],
    cars: Annotated[str | None, typer.Option(
        "--cars", help="'synthetic' or a ShapeNetCore car folder (default: prior.cars).")
    ] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Continue from OUT's .resume.safetensors file.")] = False,
    cache: Annotated[Path | None, typer.Option(
        "--cache", help="SDF sample cache folder (default ~/.cache/panomap/sdf/<cars>).")
    ] = None,
    config: options.Config = None,
    sets: options.Set = None,
) -> None:
    """Sample SDFs of the training cars (cached) and train the DeepSDF-style prior.

    Sizes, epochs and the time limit are the config's prior section (`panomap config dump`),
    e.g. --set prior.epochs=100 --set prior.time_limit_min=30; threads are train.num_threads.
    """
    from rich.console import Console
    from rich.table import Table

    from panomap.device import use_threads
    from panomap.errors import ConfigError
    from panomap.instance.sdf_samples import build_cache, load_cache
    from panomap.instance.shapes import training_shapes
    from panomap.instance.train_prior import train_prior

    cfg = options.resolve(config, sets)
    p = cfg.prior
    cars = cars or p.cars
    use_threads(cfg.train.num_threads)
    cache = cache or _default_cache(cars)
    began = time.monotonic()
    paths = build_cache(training_shapes(cars, p.shapes), cache, p.samples_per_shape)
    if len(paths) < 2:
        raise ConfigError(f"{cars}: gave {len(paths)} shape(s); the prior needs at least two.")
    data = load_cache(paths)
    prior = train_prior(data, [q.stem for q in paths], out, p, resume=resume)
    hist = prior.info["loss_history"]
    table = Table(title="category prior")
    for key, value in [
        ("shapes", len(paths)), ("epochs done", prior.info["epochs_done"]),
        ("final clamped L1 (unit cube)", f"{hist[-1]:.5f}"),
        ("parameters", sum(q.numel() for q in prior.decoder.parameters())),
        ("file size", f"{out.stat().st_size / 1e6:.2f} MB"),
        ("wall time", f"{time.monotonic() - began:.0f} s"), ("written", str(out)),
    ]:
        table.add_row(key, str(value))
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.add_typer(prior_app, name="prior")
