"""``panomap instances``: extract the cars of a sequence, complete them, build the panoptic map.

Writes ``RUN/instances/<id>.ply`` (completed car, world frame), ``RUN/instances/observed/<id>.npz``
(the car's points and sensor origins, for evaluation and baselines), ``RUN/instances/
instances.json`` (box, points, fit loss, residual, heading flip and completion per car; skipped
cars) and ``RUN/mesh/panoptic.ply``.

A completion whose residual (mean distance of the car's points to it) exceeds
``instance.max_fit_residual_m`` is not pasted: the prior does not explain that car, so the
panoptic map keeps the scene's own faces in its box, tagged with its instance id, and the table
marks it ``"completion": "scene"`` (``"prior"`` where the completed mesh replaced them).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from panomap.config import InstanceConfig
from panomap.errors import DataError
from panomap.instance.extract import CarObservation, extract_instances
from panomap.instance.fit import fit_car
from panomap.instance.layout import InstanceFiles
from panomap.instance.panoptic import CAR_TRAIN_ID, face_labels, merge_cars, write_panoptic_ply
from panomap.io.atomic import atomic_write, atomic_write_text
from panomap.io.swap import new_folder

if TYPE_CHECKING:
    import torch


@dataclass
class InstanceSummary:
    completed: list[dict] = field(default_factory=list)
    skipped_sparse: dict[int, int] = field(default_factory=dict)
    failed: list[int] = field(default_factory=list)
    panoptic_path: Path | None = None
    scene_mesh_used: bool = False
    fit_cpu_s: dict[int, float] = field(default_factory=dict)  # instance id -> CPU s of its fit


def resolve_prior(path: str | Path) -> Path:
    """The prior as given; the default ``priors/car.safetensors`` (or the old default
    ``priors/car.pt``) falls back to the packaged one when run outside the repository, so an
    installed panomap finds its shipped prior."""
    p = Path(path)
    if p.is_file():
        return p
    shipped = Path(__file__).resolve().parent.parent / "priors" / "car.safetensors"
    if p in (Path("priors/car.safetensors"), Path("priors/car.pt")) and shipped.is_file():
        return shipped
    raise DataError(f"{path}: prior file does not exist (train one with 'panomap prior train').")


def _scene_arrays(path: Path):
    from panomap.mesh.ply import read_semantic_ply

    if not path.is_file():
        return None
    m = read_semantic_ply(path)
    return m["vertices"], m["faces"], face_labels(m["faces"], m["semantic"].astype(np.int64))


def _write_car(path: Path, mesh, instance_id: int) -> None:
    """A completed car with its class and instance on every vertex, like the panoptic map."""
    from panomap.io.labels import train_colors
    from panomap.mesh.ply import SEMANTIC_TRAIN, write_ply

    n = len(mesh.vertices)
    rgb = train_colors(np.full(n, CAR_TRAIN_ID))
    write_ply(path, mesh.vertices, mesh.faces, vertex={
        "red": (rgb[:, 0], "u1"), "green": (rgb[:, 1], "u1"), "blue": (rgb[:, 2], "u1"),
        SEMANTIC_TRAIN: (np.full(n, CAR_TRAIN_ID), "u1"), "instance": (np.full(n, instance_id),
                                                                       "u4")})


def complete_cars(cars: list[CarObservation], prior, cfg: InstanceConfig, out_dir: Path,
                  progress: bool = True
                  ) -> tuple[list[dict], list[tuple], list[int], dict[int, float]]:
    """Fit every car; write its mesh and points; return (records, merge items, failed ids,
    CPU seconds of each fit). The seconds stay out of instances.json, which the same seed
    writes byte for byte again.

    A merge item is (instance id, completed mesh or None, box): None where the residual is over
    the threshold and the scene's own geometry stays."""
    from tqdm import tqdm

    records, items, failed, seconds = [], [], [], {}
    (out_dir / "observed").mkdir(parents=True, exist_ok=True)
    for car in tqdm(cars, desc="cars", unit="car", disable=not progress):
        atomic_write(out_dir / "observed" / f"{car.instance_id}.npz",
                     lambda tmp, car=car: np.savez_compressed(
                         tmp, points=car.points.astype(np.float32),
                         origins=car.origins.astype(np.float32)), ".npz")
        cpu0 = time.process_time()  # CPU, not wall: the figure #31 targets, steady on a shared box
        result = fit_car(prior, car.box, car.points, car.origins, cfg)
        fit_cpu_s = time.process_time() - cpu0
        if result is None:
            failed.append(car.instance_id)
            continue
        _write_car(out_dir / f"{car.instance_id}.ply", result.mesh, car.instance_id)
        fits = result.residual_m <= cfg.max_fit_residual_m
        # The scene faces that go (or stay, tagged) are those in the observed box: where the
        # car's points are. The fit's corrected box only places the completion.
        items.append((car.instance_id, result.mesh if fits else None, car.box))
        records.append({"instance_id": car.instance_id, "num_points": int(len(car.points)),
                        **result.box.to_json(), "fit_loss": result.loss,
                        "residual_m": result.residual_m,
                        "completion": "prior" if fits else "scene",
                        "flipped": result.flipped, "mesh": f"{car.instance_id}.ply"})
        seconds[car.instance_id] = fit_cpu_s
    return records, items, failed, seconds


def run_instances(files: InstanceFiles, dataset, cfg: InstanceConfig, keyframe_every: int,
                  cars: list[CarObservation] | None = None, progress: bool = True,
                  device: torch.device | str = "cpu") -> InstanceSummary:
    """The whole command; ``cars`` may come from a detections file instead of the labels. The
    fits run on ``device`` (the run's, chosen by :func:`panomap.device.pick_device`). ``files``
    names what it reads and writes (a :class:`panomap.run.RunFolder`)."""
    from panomap.instance.prior import CarPrior

    prior_path = resolve_prior(cfg.prior_path)
    prior = CarPrior.load(prior_path, device)
    if cars is None:
        cars, skipped = extract_instances(dataset, cfg.min_points, keyframe_every,
                                          cfg, progress=progress)
    else:
        skipped = {c.instance_id: len(c.points) for c in cars if len(c.points) < cfg.min_points}
        cars = [c for c in cars if len(c.points) >= cfg.min_points]
    # Everything goes into a new folder that replaces RUN/instances whole when it is complete:
    # a kill leaves the old folder (and its eval.json, which scored it), never a mix.
    with new_folder(files.instances_dir) as out_dir:
        summary = _complete_into(out_dir, files, cars, skipped, prior, prior_path, cfg,
                                 progress)
    return summary


def _complete_into(out_dir: Path, files: InstanceFiles, cars: list[CarObservation],
                   skipped: dict[int, int], prior, prior_path: Path, cfg: InstanceConfig,
                   progress: bool) -> InstanceSummary:
    records, items, failed, seconds = complete_cars(cars, prior, cfg, out_dir, progress)
    summary = InstanceSummary(records, skipped, failed, fit_cpu_s=seconds)
    scene = _scene_arrays(files.mesh_path)
    summary.scene_mesh_used = scene is not None
    if scene is None:
        scene = (np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64))
    pan = merge_cars(*scene, items, margin_m=cfg.box_margin_m)
    summary.panoptic_path = files.panoptic_path
    write_panoptic_ply(summary.panoptic_path, pan)
    doc = {"prior": str(prior_path), "max_fit_residual_m": cfg.max_fit_residual_m,
           "cars": records,
           "skipped_sparse": {str(k): v for k, v in summary.skipped_sparse.items()},
           "failed": failed, "min_points": cfg.min_points}
    # The new folder's own instances.json: files.instances_json once the folder is swapped in.
    atomic_write_text(out_dir / files.instances_json.name, json.dumps(doc, indent=1) + "\n")
    return summary
