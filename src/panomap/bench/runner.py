"""Run one bench experiment into ``OUT/runs/<key>/`` and keep its result in ``OUT/results/``.

Resumable at two levels: a result file (written atomically, last) marks an experiment done and
it is never run again while the bench's settings stay the same (the file keeps a hash of the
experiment's config and the settings that shape it); an interrupted training continues from
its run folder's checkpoint.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from panomap.bench.experiments import BenchSettings, Experiment, experiment_config
from panomap.config import Config
from panomap.io.atomic import atomic_write_text


def result_path(out: Path, key: str) -> Path:
    return Path(out) / "results" / f"{key}.json"


def load_result(out: Path, key: str, settings_sha: str | None = None) -> dict | None:
    """The result file of ``key``; with ``settings_sha``, None when it was made under other
    settings (or before results kept theirs), so that the experiment runs again."""
    path = result_path(out, key)
    result = json.loads(path.read_text()) if path.is_file() else None
    if result is not None and settings_sha is not None \
            and result.get("settings_sha") != settings_sha:
        return None
    return result


def settings_sha(exp: Experiment, settings: BenchSettings) -> str:
    """What an experiment's result depends on: its whole config, the city and the TSDF voxel."""
    what = {"config": experiment_config(exp, settings).model_dump(mode="json"),
            "city": settings.city, "seed": settings.seed, "tsdf_voxel_m": settings.tsdf_voxel_m}
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def _save_result(out: Path, key: str, result: dict) -> None:
    atomic_write_text(result_path(out, key), json.dumps(result, indent=2, default=float))


def open_run(run_dir: Path, cfg: Config, data: Path):
    """The experiment's :class:`panomap.Run`: continued if it holds a checkpoint or a model of
    this config, else made afresh (a folder left by another config is replaced)."""
    from panomap.run import Run

    run = Run(run_dir)
    if run.holds_results() and run.config_path.is_file() and run.config == cfg:
        return run
    return Run.create(run_dir, cfg, data, overwrite=True, latest=False)


def run_panomap(cfg: Config, data: Path, run_dir: Path, progress: bool) -> dict:
    """Train (or finish training), mesh and score one panomap map with the Run stages."""
    run = open_run(run_dir, cfg, data)
    if run.scene_model.is_file() and run.map_summary.is_file():
        summary = run.read_json(run.map_summary)
    else:
        summary = run.train(resume=True, progress=progress)
    t0 = time.perf_counter()
    run.mesh(progress=progress)
    mesh_s = time.perf_counter() - t0
    out = run.evaluate()
    return out | {"map_s": summary.get("wall_s", 0.0), "mesh_s": mesh_s,
                  "time_s": summary.get("wall_s", 0.0) + mesh_s,
                  "iterations": summary.get("iterations"), "keyframes": summary.get("keyframes"),
                  "loss_terms": summary.get("loss_terms")}


def run_experiment(exp: Experiment, settings: BenchSettings, data: Path, out: Path,
                   progress: bool = True) -> dict:
    """The experiment's result, from its result file if it already finished with these
    settings."""
    sha = settings_sha(exp, settings)
    done = load_result(out, exp.key, sha)
    if done is not None:
        return done
    cfg = experiment_config(exp, settings)
    run_dir = Path(out) / "runs" / exp.key
    run_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if exp.method == "panomap":
        result = run_panomap(cfg, data, run_dir, progress)
    elif exp.method == "siren":
        from panomap.bench.siren import run_siren_baseline

        result = run_siren_baseline(data, cfg, run_dir, progress=progress, resume=True)
    elif exp.method == "tsdf":
        from panomap.run import Run

        run = Run.create(run_dir, cfg, data, overwrite=True, latest=False)
        result = run.tsdf_baseline(settings.tsdf_voxel_m, out=run, progress=progress)
    else:
        raise ValueError(f"unknown bench method {exp.method!r}")
    result = {**result, "key": exp.key, "labels": exp.labels, "preset": exp.preset,
              "overrides": exp.overrides, "settings_sha": sha,
              "experiment_s": time.perf_counter() - t0}
    _save_result(out, exp.key, _plain(result))
    return result


def _plain(obj):
    """JSON-safe copy (numpy scalars and arrays to Python)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj
