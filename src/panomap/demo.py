"""``panomap demo`` end to end: simulate -> map -> mesh -> eval -> cars completed by the prior
(panoptic map) -> TSDF baseline -> table + PNGs.

Every stage writes into one run folder (``results/<timestamp>/`` unless told otherwise):
``data/`` (the simulated city), ``config.yaml``, ``scene_model.pt``, ``mesh/scene.ply``,
``metrics.json``, ``instances/`` and ``mesh/panoptic.ply``, ``tsdf/`` (the baseline's mesh and
metrics), ``render_*.png`` and ``demo.json``.
With ``resume`` the simulation, the mapping (from its checkpoint) and the TSDF baseline are
not run again when their output exists; meshing, evaluation, instances and renders are.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from rich.console import Console

from panomap.config import Config, load_config, with_overrides


def merged_config(name: str, overrides: dict[str, Any] | None) -> Config:
    """A preset with some fields replaced, e.g. ``{"train": {"final_iterations": 20}}``."""
    return with_overrides(load_config(name), f"{name} + demo overrides", **(overrides or {}))


def _stage(con: Console, name: str) -> float:
    con.rule(f"[bold]{name}")
    return time.perf_counter()


def _simulate(data: Path | None, run_dir: Path, preset: str, seed: int, con: Console) -> Path:
    from panomap.sim import simulate

    if data is not None:
        return Path(data)
    data = run_dir / "data"
    if not (data / "ground_truth" / "points.ply").is_file():
        t0 = _stage(con, f"simulate '{preset}' (seed {seed})")
        simulate(preset, seed, data, progress=True)
        con.print(f"simulated in {time.perf_counter() - t0:.0f} s")
    return data


def _map(data: Path, run_dir: Path, cfg: Config, resume: bool, con: Console) -> float:
    from panomap.device import pick_device
    from panomap.io import open_dataset
    from panomap.runs import write_resolved_config
    from panomap.scene.checkpoint import CHECKPOINT_NAME
    from panomap.scene.trainer import Trainer

    summary_path = run_dir / "map_summary.json"
    if resume and summary_path.is_file() and (run_dir / "scene_model.pt").is_file():
        return float(json.loads(summary_path.read_text()).get("wall_s", 0.0))
    t0 = _stage(con, "map (panomap)")
    write_resolved_config(run_dir, cfg)
    trainer = Trainer(cfg, open_dataset(data), run_dir, pick_device(cfg.train.device))
    if resume and (run_dir / CHECKPOINT_NAME).is_file():
        trainer.load_checkpoint(run_dir / CHECKPOINT_NAME)
    summary = trainer.run(progress=True)
    summary["wall_s"] = time.perf_counter() - t0
    summary_path.write_text(json.dumps(summary, indent=2, default=float))
    return summary["wall_s"]


def _panoptic(data: Path, run_dir: Path, cfg: Config, con: Console) -> dict:
    """Complete the parked cars with the shipped prior and write ``mesh/panoptic.ply``."""
    from panomap.instance.pipeline import run_instances
    from panomap.io import open_dataset

    t0 = _stage(con, "instances: complete cars with the category prior")
    s = run_instances(run_dir, open_dataset(data), cfg.instance, cfg.sampling.keyframe_every)
    out = {"completed": len(s.completed), "skipped_sparse": len(s.skipped_sparse),
           "failed": len(s.failed), "panoptic": str(s.panoptic_path),
           "time_s": time.perf_counter() - t0}
    con.print(f"completed {out['completed']} cars, skipped {out['skipped_sparse']} with fewer "
              f"than {cfg.instance.min_points} points, {out['failed']} failed: {s.panoptic_path}")
    return out


def run_demo(out: Path | None = None, preset: str = "small", seed: int = 0,
             config: str = "cpu", tsdf_voxel_m: float = 0.1, data: Path | None = None,
             overrides: dict[str, Any] | None = None, resume: bool = False,
             render: bool = True, instances: bool = True) -> dict:
    """Run the whole demo; returns {"panomap": metrics, "tsdf": metrics, ...}."""
    from panomap.baseline.run import run_tsdf_baseline
    from panomap.commands.meshing import mesh_run, mesh_summary
    from panomap.commands.scoring import evaluate_run, print_results
    from panomap.runs import new_run_dir

    con = Console()
    t_all = time.perf_counter()
    run_dir = new_run_dir(out)
    cfg = merged_config(config, overrides)
    data = _simulate(data, run_dir, preset, seed, con)
    map_s = _map(data, run_dir, cfg, resume, con)

    t0 = _stage(con, f"mesh at {cfg.mesh.resolution_m:g} m")
    sm = mesh_run(run_dir, cfg.mesh)
    con.print(mesh_summary(sm))
    mesh_s = time.perf_counter() - t0

    _stage(con, "evaluate panomap")
    ours = evaluate_run(run_dir, data / "ground_truth", cfg.eval)
    ours |= {"time_s": map_s + mesh_s, "map_s": map_s, "mesh_s": mesh_s}
    panoptic = _panoptic(data, run_dir, cfg, con) if instances else None

    tsdf_dir = run_dir / "tsdf"
    if resume and (tsdf_dir / "metrics.json").is_file():
        tsdf = json.loads((tsdf_dir / "metrics.json").read_text())
    else:
        _stage(con, f"TSDF baseline at {tsdf_voxel_m:g} m")
        tsdf = run_tsdf_baseline(data, "00", cfg, tsdf_voxel_m, tsdf_dir, data / "ground_truth")

    renders = {}
    if render:
        from panomap.viz.render import render_ply

        _stage(con, "render")
        renders["panomap"] = str(render_ply(sm.path, run_dir / "render_panomap.png",
                                            f"panomap ({preset} city)"))
        renders["tsdf"] = str(render_ply(tsdf_dir / "mesh" / "scene.ply",
                                         run_dir / "render_tsdf.png",
                                         f"TSDF {tsdf_voxel_m:g} m ({preset} city)"))
    results = {"panomap": ours, "tsdf": tsdf}
    ratio = tsdf["memory"]["map_bytes"] / max(ours["memory"]["map_bytes"], 1)
    summary = {"run_dir": str(run_dir), "data": str(data), "preset": preset, "seed": seed,
               "config": config, "overrides": overrides or {}, "tsdf_voxel_m": tsdf_voxel_m,
               "memory_ratio_tsdf_over_panomap": ratio, "renders": renders, "instances": panoptic,
               "total_s": time.perf_counter() - t_all, **results}
    (run_dir / "demo.json").write_text(json.dumps(summary, indent=2, default=float))
    _stage(con, "result")
    print_results(results, f"panomap vs TSDF on the '{preset}' city")
    near = (ours.get("semantic_nearest_map_point") or {}).get("miou")
    if near is not None:
        con.print(f"panomap mIoU by the nearest labelled map point (the paper's colouring rule) "
                  f"instead of the semantic head: {100 * near:.2f} %")
    con.print(f"map memory: TSDF / panomap = {ratio:.0f}x; total {summary['total_s']:.0f} s; "
              f"results in {run_dir}")
    return summary
