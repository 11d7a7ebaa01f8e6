"""``panomap bench paper``: the paper's Tables I-IV in one command."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

bench_app = typer.Typer(help="Reproduce the paper's evaluation.", no_args_is_help=True)


@bench_app.command("paper")
def paper(
    data: Annotated[Path | None, typer.Argument(
        help="A simulated city with ground_truth/ (default: simulate one into OUT/data).")] = None,
    quick: Annotated[bool, typer.Option(
        "--quick", help="The same tables on 'tiny' with short training (CI, a few minutes).")
    ] = False,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Run folder (default results/<time>/); rerun it to resume.")] = None,
    no_growth: Annotated[bool, typer.Option(
        "--no-growth", help="Skip Table III's memory-vs-scans curve (it simulates a long "
        "sequence).")] = False,
    tables_only: Annotated[bool, typer.Option(
        "--tables-only", help="Run nothing: write the tables of the experiments that --out "
        "has finished so far.")] = False,
    growth_scans: Annotated[str | None, typer.Option(
        "--growth-scans", help="Scan counts of the growth curve, e.g. 100,300,1000 (default: "
        "those; --quick: 4,7,10).")] = None,
) -> None:
    """Tables I-IV (sampling, encodings, memory, reconstruction) with the paper's numbers."""
    from panomap.bench.paper import run_paper_bench
    from panomap.errors import DataError
    from panomap.run import timestamped_dir

    if data is not None and not (Path(data) / "ground_truth" / "points.ply").is_file():
        raise DataError(f"{data}: has no ground_truth/points.ply; the tables need a simulated "
                        "city (panomap simulate) or no DATA to simulate one.")
    from dataclasses import replace

    from panomap.bench.experiments import FULL, QUICK
    from panomap.errors import ConfigError

    settings = QUICK if quick else FULL
    if growth_scans is not None:
        try:
            counts = tuple(int(n) for n in growth_scans.split(","))
        except ValueError:
            counts = ()
        if not counts or min(counts) < 1:
            raise ConfigError(f"--growth-scans must be positive counts like 100,300,1000, not "
                              f"'{growth_scans}'.")
        settings = replace(settings, growth_scans=counts)
    out_dir = out if out is not None else timestamped_dir(Path("results"), "bench-paper-")
    run_paper_bench(out_dir, data=data, quick=quick, settings=settings, growth=not no_growth,
                    tables_only=tables_only)


def register(app: typer.Typer) -> None:
    app.add_typer(bench_app, name="bench")
