"""``panomap bench paper``: the paper's Tables I-IV on a simulated city, in one run folder.

OUT/ holds ``data/`` (the bench city, unless DATA is given), ``growth_data/`` (the long
sequence of the growth curve), ``runs/<key>/`` (each map), ``results/<key>.json`` (each
experiment's scores; a finished experiment is never run again), ``tables.md``, ``tables.csv``,
``table1.png`` ... ``table4.png`` and ``bench.json`` (settings and timings). Table IV comes
under three protocols: the paper's, PRBonn's and ``surface`` (against the city's exact mesh).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

from rich.console import Console

from panomap.bench.experiments import FULL, QUICK, BenchSettings, experiment_phases
from panomap.bench.runner import load_result, run_experiment, settings_sha
from panomap.io.atomic import atomic_write_text


def ensure_city(path: Path, preset: str, seed: int, num_scans: int | None = None) -> Path:
    """Simulate ``preset`` into ``path`` unless a finished simulation is already there."""
    from panomap.sim import simulate

    if not (path / "ground_truth" / "sim.json").is_file():
        simulate(preset, seed, path, num_scans=num_scans, progress=True)
    return path


def _growth(out: Path, data: Path, settings: BenchSettings, progress: bool,
            con: Console) -> dict:
    from panomap.bench.growth import memory_growth

    done = load_result(out, "growth")
    if done is not None and done.get("requested_scans") == list(settings.growth_scans) \
            and done.get("settings") == _growth_settings(settings):
        return done
    con.rule(f"[bold]memory growth on '{settings.growth_city}' {settings.growth_scans}")
    if settings.growth_city != settings.city:  # else the bench city is the long sequence
        data = ensure_city(out / "growth_data", settings.growth_city, settings.seed,
                           max(settings.growth_scans))
    growth = memory_growth(data, settings.growth_scans, settings.tsdf_voxel_m, progress)
    growth["requested_scans"] = list(settings.growth_scans)
    growth["settings"] = _growth_settings(settings)
    atomic_write_text(out / "results" / "growth.json", json.dumps(growth, indent=2))
    return growth


def _growth_settings(settings: BenchSettings) -> dict:
    return {"city": settings.growth_city, "seed": settings.seed,
            "tsdf_voxel_m": settings.tsdf_voxel_m}


def run_paper_bench(out: Path, data: Path | None = None, quick: bool = False,
                    settings: BenchSettings | None = None, progress: bool = True,
                    growth: bool = True, tables_only: bool = False) -> dict:
    """Run (or finish) every experiment, then write the tables and figures into ``out``.

    ``tables_only`` runs nothing: the tables show the experiments finished so far ("-" for the
    others), e.g. to look at an interrupted run.
    """
    import torch

    from panomap.bench.figures import write_figures
    from panomap.bench.table_surface import table_surface
    from panomap.bench.tables import build_tables, to_csv, to_markdown

    # One thread: on a shared 2-core machine a second OpenMP thread mostly spin-waits
    # (docs/benchmarks-log/speed.md "Training throughput").
    torch.set_num_threads(1)
    settings = settings or (QUICK if quick else FULL)
    con = Console()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    if data is not None:
        data = Path(data)
    else:
        data = out / "data" if tables_only else ensure_city(out / "data", settings.city,
                                                            settings.seed)
    phases = experiment_phases(settings)
    exps = phases[0] + phases[1]
    results, timings = {}, {}
    grow = None
    for phase, todo in enumerate(phases):
        for exp in todo:
            # --tables-only shows what is there; a run reruns what other settings made
            done = load_result(out, exp.key, None if tables_only else settings_sha(exp, settings))
            if tables_only:
                if done is not None:
                    results[exp.key], timings[exp.key] = done, done.get("experiment_s")
                continue
            n = len(results) + 1
            con.rule(f"[bold]{n}/{len(exps)} {exp.key}[/] ({exp.method}, {exp.preset}.yaml) "
                     f"{'done' if done is not None else 'running'}")
            t0 = time.perf_counter()
            results[exp.key] = done or run_experiment(exp, settings, data, out, progress)
            timings[exp.key] = results[exp.key].get("experiment_s", time.perf_counter() - t0)
        if phase == 0 and growth:
            grow = (load_result(out, "growth") if tables_only
                    else _growth(out, data, settings, progress, con))
    tables = build_tables(results, exps, settings, grow) + [table_surface(results, exps)]
    header = (f"panomap bench paper{' --quick' if quick else ''}: city '{settings.city}' "
              f"seed {settings.seed}, data {data}.")
    atomic_write_text(out / "tables.md", to_markdown(tables, header))
    atomic_write_text(out / "tables.csv", to_csv(tables))
    figures = write_figures(tables, out)
    summary = {"settings": asdict(settings), "data": str(data), "quick": quick,
               "finished": [k for k in results], "tables_only": tables_only,
               "experiments": [e.key for e in exps], "experiment_s": timings,
               "total_s_this_session": time.perf_counter() - t_all,
               "figures": [str(p) for p in figures]}
    atomic_write_text(out / "bench.json", json.dumps(summary, indent=2, default=float))
    con.print((out / "tables.md").read_text(), markup=False, highlight=False)
    con.print(f"wrote {out / 'tables.md'}, {out / 'tables.csv'} and {len(figures)} figures")
    return summary
