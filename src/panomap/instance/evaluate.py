"""``panomap eval-instances``: every completion method against the true car meshes.

For each completed car (matched to ``ground_truth/instances.json`` by instance id) the true mesh
is sampled on its whole surface, hidden side included, and compared with the prior's completion,
Open3D Poisson and ball pivoting, a per-instance SIREN, and the scene map's own mesh cropped to
the car's box. Metrics are both Chamfer definitions and F-scores at 0.05 m and 0.1 m, from
:func:`panomap.eval.metrics.reconstruction_metrics`.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.eval.metrics import metrics_from_distances, nearest_distances
from panomap.instance.baselines import SirenSettings, ball_pivoting_mesh, poisson_mesh, siren_mesh
from panomap.instance.box import CarBox
from panomap.instance.comparison import render_comparison
from panomap.instance.instances_json import read_completed, read_truth
from panomap.instance.layout import InstanceFiles
from panomap.instance.panoptic import inside_car
from panomap.io.atomic import atomic_write, atomic_write_text
from panomap.mesh.sample import load_mesh, sample_mesh_points

# "chosen" is what the panoptic map holds: the prior's completion where it fitted the car's
# points, the scene crop where the pipeline kept the scene's geometry (``"completion": "scene"``).
METHODS = ("prior", "poisson", "bpa", "siren", "scene", "chosen")


@dataclass(frozen=True)
class EvalSettings:
    methods: tuple[str, ...] = METHODS
    num_points: int = 20_000
    siren_steps: int = 500
    thresholds_m: tuple[float, float] = (0.05, 0.1)
    render: bool = False  # RUN/instances/compare/<id>.png per car


def _read_observed(path: Path) -> dict[str, np.ndarray]:
    """A car's points and sensor origins as written by ``panomap instances``."""
    if not path.is_file():
        raise DataError(f"{path}: does not exist (run 'panomap instances' first).")
    try:
        with np.load(path, allow_pickle=False) as npz:
            if not {"points", "origins"} <= set(npz.files):
                raise DataError(f"{path}: lacks the 'points' and 'origins' arrays.")
            out = {k: npz[k].astype(np.float64) for k in ("points", "origins")}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as err:  # truncated or foreign
        raise DataError(f"{path}: cannot be read as a .npz file ({err.__class__.__name__}).") \
            from None
    if out["points"].ndim != 2 or out["points"].shape[1:] != (3,) or \
            out["origins"].shape != out["points"].shape:
        raise DataError(f"{path}: 'points' and 'origins' must be two (N, 3) arrays.")
    return out


def _scene_crop(files: InstanceFiles, box: CarBox, cache: dict):
    """The scene map's mesh faces whose centroid lies in the car's box (grown by 0.2 m)."""
    import trimesh

    if "scene" not in cache:
        path = files.mesh_path
        cache["scene"] = trimesh.load(path, process=False) if path.is_file() else None
    scene = cache["scene"]
    if scene is None:
        return None
    # The same faces the panoptic map replaces by the completed car.
    inside = inside_car(scene.triangles_center, box, margin_m=0.2, ground_clear_m=0.08)
    return scene.submesh([np.flatnonzero(inside)], append=True) if inside.any() else None


def _method_mesh(method: str, files: InstanceFiles, rec: dict, obs, box: CarBox, cfg, cache):
    if method == "prior":
        return load_mesh(files.instances_dir / rec["mesh"])
    if method == "poisson":
        return poisson_mesh(obs["points"], obs["origins"], box)
    if method == "bpa":
        return ball_pivoting_mesh(obs["points"], obs["origins"])
    if method == "siren":
        return siren_mesh(obs["points"], obs["origins"], box, SirenSettings(steps=cfg.siren_steps))
    if method == "scene":
        return _scene_crop(files, box, cache)
    if method == "chosen":
        chosen = "scene" if rec.get("completion") == "scene" else "prior"
        return _method_mesh(chosen, files, rec, obs, box, cfg, cache)
    raise DataError(f"unknown method '{method}'; choose from {', '.join(METHODS)}.")


def _metrics(mesh, gt_pts: np.ndarray, cfg: EvalSettings) -> dict | None:
    """Both Chamfer distances and the F-score at each threshold, keyed ``f_<threshold>``."""
    if mesh is None or len(mesh.faces) == 0:
        return None
    pred = sample_mesh_points(mesh, cfg.num_points, seed=1)
    # The nearest distances do not depend on the threshold: look them up once for all of them.
    acc, comp = nearest_distances(pred, gt_pts), nearest_distances(gt_pts, pred)
    scores = [metrics_from_distances(acc, comp, t) for t in cfg.thresholds_m]
    out = {"chamfer_sq_m2": scores[0]["chamfer_sq_m2"], "chamfer_l1_m": scores[0]["chamfer_l1_m"]}
    out.update({f"f_{t:g}": s["fscore"] for t, s in zip(cfg.thresholds_m, scores, strict=True)})
    return out


def score_completion(mesh, truth, cfg: EvalSettings = EvalSettings()) -> dict | None:
    """One completion (a world trimesh, or None) against the whole true mesh of its car: both
    Chamfer distances and the F-score at each threshold, as in :func:`evaluate_run`."""
    return _metrics(mesh, sample_mesh_points(truth, cfg.num_points, seed=0), cfg)


def evaluate_run(files: InstanceFiles, gt_dir: Path, cfg: EvalSettings = EvalSettings(),
                 progress: bool = True) -> dict:
    """Per-car and mean metrics per method; also written to ``RUN/instances/eval.json``.
    ``files`` names what it reads and writes (a :class:`panomap.run.RunFolder`)."""
    from tqdm import tqdm

    gt_dir = Path(gt_dir)
    # Both files are checked field by field; their ids and mesh names cannot leave their folder.
    done = read_completed(files.instances_json)
    truth = read_truth(gt_dir / "instances.json")
    cars, cache = [], {}
    for rec in tqdm(done["cars"], desc="eval cars", unit="car", disable=not progress):
        iid = rec["instance_id"]
        if iid not in truth:
            continue
        obs = _read_observed(files.observed_dir / f"{iid}.npz")
        box = CarBox(np.array(rec["center_m"]), np.array(rec["size_m"]), rec["yaw_rad"])
        gt_mesh = load_mesh(truth[iid]["mesh_path"])
        gt_pts = sample_mesh_points(gt_mesh, cfg.num_points, seed=0)
        row = {"instance_id": iid, "num_points": rec["num_points"],
               "car_type": truth[iid].get("car_type"), "methods": {}}
        meshes = {}
        for method in cfg.methods:
            meshes[method] = _method_mesh(method, files, rec, obs, box, cfg, cache)
            row["methods"][method] = _metrics(meshes[method], gt_pts, cfg)
            if meshes[method] is not None and method not in ("prior", "scene", "chosen"):
                out = files.instance_baselines_dir / method / f"{iid}.ply"
                atomic_write(out, lambda tmp, m=meshes[method]: m.export(tmp, file_type="ply"))
        if cfg.render:
            render_comparison(files.instance_compare_dir / f"{iid}.png", box,
                              obs["points"], gt_mesh, meshes, row["methods"])
        cars.append(row)
    report = {"num_cars": len(cars), "cars": cars, "mean": _means(cars, cfg.methods, True),
              "mean_own": _means(cars, cfg.methods, False)}
    atomic_write_text(files.instances_eval, json.dumps(report, indent=1) + "\n")
    return report


def _means(cars: list[dict], methods, common: bool) -> dict:
    """Per-method means: over the cars where every method made a mesh (``common``, the fair
    comparison), or over each method's own successes; with the number of cars averaged."""
    if common:
        cars = [c for c in cars if all(c["methods"].get(m) for m in methods)]
    out = {}
    for m in methods:
        rows = [c["methods"][m] for c in cars if c["methods"].get(m)]
        if rows:
            out[m] = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
            out[m]["cars"] = len(rows)
    return out


def summary_rows(report: dict) -> list[tuple[str, ...]]:
    """Table rows (method, CD sq, CD L1, F@0.05, F@0.1, cars) of the means."""
    rows = []
    for m, v in report["mean"].items():
        rows.append((m, f"{v['chamfer_sq_m2']:.4f}", f"{v['chamfer_l1_m']:.3f}",
                     f"{v['f_0.05']:.3f}", f"{v['f_0.1']:.3f}", str(v["cars"])))
    return rows
