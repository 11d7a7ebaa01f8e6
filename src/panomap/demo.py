"""``panomap demo`` end to end: simulate -> map -> mesh -> eval -> cars completed by the prior
(panoptic map) -> TSDF baseline -> table + PNGs, each stage a step of one :class:`panomap.Run`.

Every stage writes into one run folder (``results/<timestamp>/`` unless told otherwise; see
:mod:`panomap.run` for its layout), plus ``data/`` (the simulated city) and ``demo.json``.
With ``resume`` the simulation, the mapping (from its checkpoint) and the TSDF baseline are
not run again when their output exists; meshing, evaluation, instances and renders are.
"""

from __future__ import annotations

import os
import shutil
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rich.console import Console

from panomap.config import Config, load_config, with_assignments, with_overrides
from panomap.errors import ConfigError
from panomap.run import RESULTS, Run, point_latest

# The city presets the demo is sized for; `city` (1 km, 3000 scans, ~7 GB) is for `simulate`.
DEMO_PRESETS = ("tiny", "small")


def merged_config(name: str, overrides: dict[str, Any] | None,
                  sets: list[str] | None = None) -> Config:
    """A preset with some fields replaced, e.g. ``{"train": {"final_iterations": 20}}``, then
    the ``section.key=value`` assignments of ``--set``."""
    cfg = with_overrides(load_config(name), f"{name} + demo overrides", **(overrides or {}))
    return with_assignments(cfg, sets or [])


def _stage(con: Console, name: str) -> float:
    con.rule(f"[bold]{name}")
    return time.perf_counter()


def resume_target(out: Path | None, base: Path = RESULTS) -> Path:
    """The run a ``--resume`` continues: ``out``, else the one ``results/latest`` points at."""
    if out is not None:
        return Path(out)
    latest = base / "latest"
    if not latest.is_dir():
        raise ConfigError(f"--resume without --out continues {latest}, which does not exist; "
                          "name the run folder with --out.")
    return latest.resolve()


@contextmanager
def _latest_on_failure_kept_honest(run: Run, fresh: bool, base: Path):
    """A fresh demo points results/latest at its folder at once (so ``--resume`` finds a crashed
    run); if it fails before writing anything, the empty folder goes and latest points back."""
    link = base / "latest"
    before = os.readlink(link) if link.is_symlink() else None
    if fresh:
        point_latest(run.root)
    try:
        yield
    except BaseException:
        if fresh and not run.holds_results() and not run.sim_data.exists():
            shutil.rmtree(run.root, ignore_errors=True)
            link.unlink(missing_ok=True)
            if before is not None:
                os.symlink(before, link)
        raise


def _simulate(run: Run, data: Path | None, preset: str, seed: int, con: Console) -> Path:
    from panomap.sim import simulate

    if data is not None:
        return Path(data)
    data = run.sim_data
    if not (data / "ground_truth" / "points.ply").is_file():
        t0 = _stage(con, f"simulate '{preset}' (seed {seed})")
        simulate(preset, seed, data, progress=True)
        con.print(f"simulated in {time.perf_counter() - t0:.0f} s")
    return data


def _map(run: Run, data: Path, resume: bool, con: Console) -> float:
    # A finished map is kept as it is, so a resumed demo reports the time it took.
    if resume and run.map_summary.is_file() and run.scene_model.is_file():
        return float(run.read_json(run.map_summary).get("wall_s", 0.0))
    _stage(con, "map (panomap)")
    _, summary = Run.map(data, run.root, None if resume else run.config, resume=resume)
    return summary["wall_s"]


def _panoptic(run: Run, cfg: Config, con: Console) -> dict:
    """Complete the parked cars with the shipped prior and write ``mesh/panoptic.ply``."""
    t0 = _stage(con, "instances: complete cars with the category prior")
    s = run.complete_instances()
    out = {"completed": len(s.completed), "skipped_sparse": len(s.skipped_sparse),
           "failed": len(s.failed), "panoptic": str(s.panoptic_path),
           "time_s": time.perf_counter() - t0}
    con.print(f"completed {out['completed']} cars, skipped {out['skipped_sparse']} with fewer "
              f"than {cfg.instance.min_points} points, {out['failed']} failed: {s.panoptic_path}")
    return out


def _tsdf(run: Run, voxel_m: float, resume: bool, con: Console) -> dict:
    tsdf = run.baseline("tsdf")
    if resume and tsdf.metrics.is_file():
        return tsdf.read_json(tsdf.metrics)
    _stage(con, f"TSDF baseline at {voxel_m:g} m")
    return run.tsdf_baseline(voxel_m, out=tsdf)


def _render(run: Run, preset: str, voxel_m: float, instances: bool, con: Console) -> dict:
    _stage(con, "render")
    out = {}
    with con.status("rendering the panomap, panoptic and TSDF meshes"):
        out["panomap"] = str(run.render(out=run.render_path("panomap"),
                                        title=f"panomap ({preset} city)"))
        if instances:
            out["panoptic"] = str(run.render(panoptic=True,
                                             title=f"panomap + completed cars ({preset} city)"))
        tsdf = run.baseline("tsdf")
        out["tsdf"] = str(tsdf.render(out=run.render_path("tsdf"),
                                      title=f"TSDF {voxel_m:g} m ({preset} city)"))
    return out


def run_demo(out: Path | None = None, preset: str | None = None, seed: int | None = None,
             config: str = "cpu", tsdf_voxel_m: float = 0.1, data: Path | None = None,
             overrides: dict[str, Any] | None = None, resume: bool = False,
             render: bool = True, instances: bool = True, base: Path = RESULTS,
             sets: list[str] | None = None) -> dict:
    """Run the whole demo; returns {"panomap": metrics, "tsdf": metrics, ...}.

    ``preset`` and ``seed`` default to the config's ``sim`` section (small, 0).
    """
    t_all = time.perf_counter()
    sim = {k: v for k, v in (("preset", preset), ("seed", seed)) if v is not None}
    fresh_cfg = with_overrides(merged_config(config, overrides, sets), "--preset/--seed", sim=sim)
    if resume:
        run = Run.open(resume_target(out, base))
        cfg = run.config if run.config_path.is_file() else fresh_cfg
    else:
        cfg = fresh_cfg
    if cfg.sim.preset not in DEMO_PRESETS:
        raise ConfigError(f"the demo runs the {' or '.join(DEMO_PRESETS)} city, not "
                          f"'{cfg.sim.preset}'; simulate larger cities with `panomap simulate "
                          f"--preset {cfg.sim.preset}`.")
    if resume:
        run.write_config(cfg)
    else:
        run = Run.create(out, cfg, base=base, latest=False)
    labels = {"config": config, "overrides": overrides or {}, "sets": sets or [],
              "tsdf_voxel_m": tsdf_voxel_m}
    with _latest_on_failure_kept_honest(run, fresh=out is None and not resume, base=base):
        return _stages(run, cfg, data, labels, resume, render, instances, t_all)


def _stages(run: Run, cfg: Config, data: Path | None, labels: dict, resume: bool, render: bool,
            instances: bool, t_all: float) -> dict:
    from panomap.eval.table import print_results
    from panomap.mesh.scene_mesh import summary_table

    con = Console()
    preset, seed, tsdf_voxel_m = cfg.sim.preset, cfg.sim.seed, labels["tsdf_voxel_m"]
    data = _simulate(run, data, preset, seed, con)
    run.record_data(data)
    map_s = _map(run, data, resume, con)

    t0 = _stage(con, f"mesh at {cfg.mesh.resolution_m:g} m")
    sm = run.mesh()
    con.print(summary_table(sm))
    mesh_s = time.perf_counter() - t0

    _stage(con, "evaluate panomap")
    with con.status("evaluating the mesh and the semantic head against the ground truth"):
        ours = run.evaluate()
    ours |= {"time_s": map_s + mesh_s, "map_s": map_s, "mesh_s": mesh_s}
    panoptic = _panoptic(run, cfg, con) if instances else None
    tsdf = _tsdf(run, tsdf_voxel_m, resume, con)
    renders = _render(run, preset, tsdf_voxel_m, instances, con) if render else {}

    results = {"panomap": ours, "tsdf": tsdf}
    ratio = tsdf["memory"]["map_bytes"] / max(ours["memory"]["map_bytes"], 1)
    summary = {"run_dir": str(run.root), "data": str(data), "preset": preset, "seed": seed,
               **labels, "memory_ratio_tsdf_over_panomap": ratio, "renders": renders,
               "instances": panoptic,
               "total_s": time.perf_counter() - t_all,
               # What the README's figures (benchmarks/readme_figures.py --run) say it ran on.
               "machine": {"cores": os.cpu_count(), "load_average_end": os.getloadavg()[0]},
               **results}
    run.write_json(run.demo_json, summary)
    _stage(con, "result")
    print_results(results, f"panomap vs TSDF on the '{preset}' city")
    near = (ours.get("semantic_nearest_map_point") or {}).get("miou")
    if near is not None:
        con.print(f"panomap mIoU by the nearest labelled map point (the paper's colouring rule) "
                  f"instead of the semantic head: {100 * near:.2f} %")
    con.print(_surface_line(results))
    con.print(f"map memory: TSDF / panomap = {ratio:.0f}x; total {summary['total_s']:.0f} s; "
              f"results in {run.root}")
    return summary


def _surface_line(results: dict[str, dict]) -> str:
    """F@0.05 / F@0.1 under protocol surface, the numbers protocol A cannot give (it scores a
    surface filled in between far rings as error)."""
    parts = []
    for name, m in results.items():
        bt = (m.get("surface") or {}).get("by_threshold") or {}
        f = [bt.get(t, {}).get("fscore") for t in ("0.05", "0.1")]
        if None not in f:
            parts.append(f"{name} {100 * f[0]:.1f} / {100 * f[1]:.1f} %")
    if not parts:
        return "protocol surface: skipped (no ground-truth mesh)."
    return "surface protocol F@0.05 / F@0.1 (vs the exact GT mesh): " + ", ".join(parts)
