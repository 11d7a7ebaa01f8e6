"""``panomap simulate``: a synthetic city scanned by a simulated LiDAR, in SemanticKITTI format."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options


def simulate_command(
    preset: Annotated[str | None, typer.Option(
        "--preset", help="tiny | small | city (default: the config's sim.preset, small).")
    ] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="Same seed, same bytes (default: sim.seed, 0).")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output folder (default: sim-PRESET).")] = None,
    preview: Annotated[bool, typer.Option(
        "--preview", help="Also write OUT/preview.png.")] = False,
    scans: Annotated[int | None, typer.Option(
        "--scans", help="Override the preset's scan count.")] = None,
    config: options.Config = None,
    sets: options.Set = None,
) -> None:
    """Generate a city, drive a HDL-64E-like LiDAR through it, write scans + ground truth."""
    from rich.console import Console
    from rich.table import Table

    from panomap.sim import get_preset, simulate

    sim = options.resolve(config, sets).sim
    chosen = get_preset(preset or sim.preset, scans or sim.num_scans)  # fails before any work
    seed = sim.seed if seed is None else seed
    out = out or Path(f"sim-{chosen.name}")
    t0 = time.perf_counter()
    simulate(chosen, seed, out, progress=chosen.name != "tiny" or chosen.num_scans > 20)
    elapsed = time.perf_counter() - t0
    png = None
    if preview:
        from panomap.viz.preview import write_preview

        png = write_preview(out)
    meta = json.loads((out / "ground_truth" / "sim.json").read_text())
    hist = meta["class_histogram"]
    table = Table(title=f"panomap simulate --preset {chosen.name} --seed {seed}")
    table.add_column("item")
    table.add_column("value", justify="right")
    rows = [
        ("scans", meta["num_scans"]),
        ("points written", f"{sum(hist.values()):,}"),
        ("raw classes", len(hist)),
        ("parked cars (instances)", meta["num_parked_cars"]),
        ("moving cars / pedestrians",
         f"{meta['num_moving_cars']} / {meta['num_pedestrians']}"),
        ("ground-truth points (5 cm)", f"{meta['gt_points']:,}"),
        ("simulation time", f"{elapsed:.1f} s"),
        ("output", str(out)),
    ]
    if png:
        rows.append(("preview", str(png)))
    for name, value in rows:
        table.add_row(name, str(value))
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate_command)
