"""A run folder to the viewer's :class:`ViewScene`: every layer the run has files for.

It lives in ``run/`` because it reads a run: the viewer (``panomap.viz.viewer``) draws scenes
and knows no run folder.

Reads, through :class:`panomap.Run`'s layout, the semantic mesh (required), the panoptic mesh
with the instances (when ``panomap instances`` ran), the scene model's map points (the replay
memory), the loss history, and the trajectory from the data the run records (or ``data``).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.run.stages import Run
from panomap.viz.viewer.scene import (
    ViewScene,
    add_cars,
    add_confidence,
    add_error,
    add_loss,
    add_mesh_layer,
    add_replay,
    add_trajectory,
    base_meta,
)


def check_viewable(run_dir: Path) -> Run:
    """The run, or one sentence when it cannot be shown (no folder, no mesh)."""
    run = Run.open(run_dir)
    if not run.mesh_path.is_file():
        raise DataError(f"{run.root}: has no {run.mesh_path.relative_to(run.root)}; make it with "
                        f"`panomap mesh {run.root}`.")
    return run


def load_cars(run: Run, pan) -> list[dict]:
    """The completed cars of the panoptic mesh, with their facts from ``instances.json``."""
    path = run.instances_dir / "instances.json"
    try:
        records = {int(r["instance_id"]): r for r in json.loads(path.read_text())["cars"]}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise DataError(f"{path}: cannot be read as the instances list ({err}).") from None
    cars = []
    for iid in np.unique(pan.face_instance[pan.face_instance > 0]):
        f = pan.faces[pan.face_instance == iid]
        used, inverse = np.unique(f.reshape(-1), return_inverse=True)
        rec = records.get(int(iid), {})
        observed = _observed(run.instances_dir / "observed" / f"{int(iid)}.npz")
        num_points, fit_loss = rec.get("num_points", len(observed)), rec.get("fit_loss")
        if not (isinstance(num_points, int) and isinstance(fit_loss, (int, float, type(None)))
                and not isinstance(num_points, bool)):
            raise DataError(f"{path}: car {int(iid)} has a point count or fit loss that is not a "
                            "number.")
        cars.append({"instance_id": int(iid), "num_points": num_points,
                     "fit_loss": float("nan") if fit_loss is None else float(fit_loss),
                     "vertices": pan.vertices[used], "faces": inverse.reshape(-1, 3),
                     "observed": observed})
    return cars


def _observed(path: Path) -> np.ndarray:
    """A car's observed points (N, 3), or none when the file is missing."""
    if not path.is_file():
        return np.zeros((0, 3), np.float32)
    try:
        with np.load(path, allow_pickle=False) as z:
            points = np.asarray(z["points"], np.float32)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
        raise DataError(f"{path}: cannot be read as a car's observed points "
                        f"({err.__class__.__name__}).") from None
    if points.ndim != 2 or points.shape[1] != 3:
        raise DataError(f"{path}: its 'points' are not an (N, 3) array.")
    return points


def _add_loss(scene: ViewScene, run: Run) -> None:
    """The loss curve, or one sentence when loss.json is not a history panomap writes."""
    history = run.read_json(run.loss_json)
    ok = isinstance(history, dict) and all(isinstance(v, list) for v in history.values())
    if ok and history:
        n = len(history.get("iteration", []))
        ok = all(len(v) == n and all(isinstance(x, (int, float)) or x is None for x in v)
                 for v in history.values())
    if not ok:
        raise DataError(f"{run.loss_json}: is not a loss history (lists of numbers of one "
                        "length, one per step).")
    add_loss(scene, {k: [float("nan") if x is None else x for x in v]
                     for k, v in history.items()})


def trajectory(dataset, keyframe_every: int, max_scans: int | None):
    """Sensor positions of every scan and of the keyframes (the trainer's choice of scans)."""
    from panomap.scene.preprocess import keyframe_indices

    poses = np.asarray(dataset.poses)
    positions = poses[:, :3, 3]
    kf = keyframe_indices(len(poses), keyframe_every, max_scans)
    return positions, positions[kf]


def semantic_scene(run: Run) -> ViewScene:
    """The scene with only its semantic mesh."""
    from panomap.mesh.ply import read_semantic_ply

    scene = ViewScene(base_meta(f"panomap: {run.root.resolve().name}"))
    m = read_semantic_ply(run.mesh_path)
    if len(m["faces"]) == 0:
        raise DataError(f"{run.mesh_path}: holds no triangles to show.")
    unlabelled = not m["semantic"].any()  # a geometry-only map: keep the PLY's own colours
    add_mesh_layer(scene, "semantic", m["vertices"], m["faces"], m["semantic"],
                   rgb=m["colors"] if unlabelled else None)
    if m["confidence"] is not None:  # meshes written before the confidence have none
        add_confidence(scene, m["confidence"])
    return scene


def run_scene(run_dir: Path, data: Path | None = None, gt: Path | None = None,
              replay: bool = True) -> ViewScene:
    """Everything ``panomap view RUN`` shows, read from the run folder."""
    run = check_viewable(run_dir)
    cfg = run.config
    scene = semantic_scene(run)
    vertices = scene.arrays["semantic_pos"].reshape(-1, 3)
    if run.panoptic_path.is_file():
        from panomap.instance.panoptic import read_panoptic_ply

        pan = read_panoptic_ply(run.panoptic_path)
        stuff = pan.face_instance == 0
        used, inverse = np.unique(pan.faces[stuff].reshape(-1), return_inverse=True)
        v_cls = np.zeros(len(pan.vertices), np.uint8)
        v_cls[pan.faces.reshape(-1)] = np.repeat(pan.face_semantic, 3)
        add_mesh_layer(scene, "panoptic", pan.vertices[used], inverse.reshape(-1, 3),
                       v_cls[used], pan.face_semantic[stuff])
        add_cars(scene, load_cars(run, pan))
    if data is not None or run.data_path is not None:
        positions, kf = trajectory(run.dataset(data), cfg.sampling.keyframe_every,
                                   cfg.data.max_scans)
        add_trajectory(scene, positions, kf)
    if replay and run.scene_model.is_file():
        from panomap.scene import SceneMap

        add_replay(scene, *SceneMap.load(run.root).map_points())
    if gt is not None:
        from panomap.eval.ground_truth import load_gt_mesh, load_gt_points
        from panomap.eval.surface import mesh_to_gt_distance

        gt_mesh = load_gt_mesh(gt)
        if gt_mesh is not None:  # the exact surface: completion between rings is no error
            add_error(scene, vertices, distances=mesh_to_gt_distance(vertices, gt_mesh),
                      reference="ground-truth mesh")
        else:
            add_error(scene, vertices, load_gt_points(gt)[0])
    if run.loss_json.is_file():
        _add_loss(scene, run)
    return scene

