"""A run folder to the viewer's :class:`ViewScene`: every layer the run has files for.

Reads ``mesh/scene.ply`` (required), ``mesh/panoptic.ply`` with ``instances/`` (when
``panomap instances`` ran), ``scene_model.pt``'s map points (the replay memory), ``loss.json``,
and the trajectory from the data (``--data``, or ``RUN/data`` as the demo writes it).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.viz.viewer.scene import (
    ViewScene,
    add_cars,
    add_error,
    add_loss,
    add_mesh_layer,
    add_replay,
    add_trajectory,
    base_meta,
)

SCENE_PLY = Path("mesh") / "scene.ply"
PANOPTIC_PLY = Path("mesh") / "panoptic.ply"
LOSS_JSON = "loss.json"


def check_viewable(run_dir: Path) -> None:
    """One sentence when the run cannot be shown (no folder, no mesh)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise DataError(f"{run_dir}: run folder does not exist.")
    if not (run_dir / SCENE_PLY).is_file():
        raise DataError(f"{run_dir}: has no {SCENE_PLY}; make it with `panomap mesh {run_dir}`.")


def load_cars(run_dir: Path, pan) -> list[dict]:
    """The completed cars of the panoptic mesh, with their facts from ``instances.json``."""
    path = run_dir / "instances" / "instances.json"
    try:
        records = {int(r["instance_id"]): r for r in json.loads(path.read_text())["cars"]}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise DataError(f"{path}: cannot be read as the instances list ({err}).") from None
    cars = []
    for iid in np.unique(pan.face_instance[pan.face_instance > 0]):
        f = pan.faces[pan.face_instance == iid]
        used, inverse = np.unique(f.reshape(-1), return_inverse=True)
        rec = records.get(int(iid), {})
        obs_path = run_dir / "instances" / "observed" / f"{int(iid)}.npz"
        observed = np.zeros((0, 3), np.float32)
        if obs_path.is_file():
            with np.load(obs_path, allow_pickle=False) as z:
                observed = z["points"]
        cars.append({"instance_id": int(iid), "num_points": rec.get("num_points", len(observed)),
                     "fit_loss": rec.get("fit_loss", float("nan")),
                     "vertices": pan.vertices[used], "faces": inverse.reshape(-1, 3),
                     "observed": observed})
    return cars


def trajectory_from_data(data: Path, keyframe_every: int, max_scans: int | None):
    """Sensor positions of every scan and of the keyframes (the trainer's choice of scans)."""
    from panomap.io import open_dataset
    from panomap.scene.stream import keyframe_indices

    poses = np.asarray(open_dataset(data).poses)
    positions = poses[:, :3, 3]
    kf = keyframe_indices(len(poses), keyframe_every, max_scans)
    return positions, positions[kf]


def run_scene(run_dir: Path, data: Path | None = None, gt: Path | None = None,
              replay: bool = True) -> ViewScene:
    """Everything ``panomap view RUN`` shows, read from the run folder."""
    from panomap.config import Config, load_config
    from panomap.mesh.ply import read_semantic_ply

    run_dir = Path(run_dir)
    check_viewable(run_dir)
    cfg = load_config(run_dir / "config.yaml") if (run_dir / "config.yaml").is_file() else Config()
    scene = ViewScene(base_meta(f"panomap: {run_dir.resolve().name}"))
    m = read_semantic_ply(run_dir / SCENE_PLY)
    if len(m["faces"]) == 0:
        raise DataError(f"{run_dir / SCENE_PLY}: holds no triangles to show.")
    add_mesh_layer(scene, "semantic", m["vertices"], m["faces"], m["semantic"])
    if (run_dir / PANOPTIC_PLY).is_file():
        from panomap.instance.panoptic import read_panoptic_ply

        pan = read_panoptic_ply(run_dir / PANOPTIC_PLY)
        stuff = pan.face_instance == 0
        used, inverse = np.unique(pan.faces[stuff].reshape(-1), return_inverse=True)
        v_cls = np.zeros(len(pan.vertices), np.uint8)
        v_cls[pan.faces.reshape(-1)] = np.repeat(pan.face_semantic, 3)
        add_mesh_layer(scene, "panoptic", pan.vertices[used], inverse.reshape(-1, 3),
                       v_cls[used], pan.face_semantic[stuff])
        add_cars(scene, load_cars(run_dir, pan))
    data = data if data is not None else (run_dir / "data" if (run_dir / "data").is_dir() else None)
    if data is not None:
        positions, kf = trajectory_from_data(data, cfg.sampling.keyframe_every, cfg.data.max_scans)
        add_trajectory(scene, positions, kf)
    if replay and (run_dir / "scene_model.pt").is_file():
        from panomap.scene.checkpoint import load_torch

        blob = load_torch(run_dir / "scene_model.pt", ("map_xyz_m", "map_train_ids"))
        add_replay(scene, np.asarray(blob["map_xyz_m"]), np.asarray(blob["map_train_ids"]))
    if gt is not None:
        from panomap.eval.ground_truth import load_gt_points

        add_error(scene, m["vertices"], load_gt_points(gt)[0])
    loss_path = run_dir / LOSS_JSON
    if loss_path.is_file():
        try:
            add_loss(scene, json.loads(loss_path.read_text()))
        except ValueError as err:
            raise DataError(f"{loss_path}: is not a loss history ({err}).") from None
    return scene
