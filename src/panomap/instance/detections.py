"""Car boxes from a detector, in KITTI tracking label format, for plugging in a real detector.

One line per box: ``frame track_id type truncated occluded alpha x1 y1 x2 y2 h w l x y z ry
[score]``, with the location the bottom centre of the box in the camera frame of that frame and
``ry`` the yaw about the camera's y axis (pointing down). Boxes of the same track are merged in
world coordinates; the car's points are the scan points inside its box in the frames it was seen.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.instance.box import CarBox
from panomap.instance.extract import CarObservation

CAR_TYPES = {"car", "van"}


@dataclass(frozen=True)
class Detection:
    frame: int
    track_id: int
    box: CarBox  # in the LiDAR frame of ``frame``
    score: float


def _parse_line(line: str, lineno: int, path: Path, velo_from_cam: np.ndarray):
    f = line.split()
    if len(f) not in (17, 18):
        raise DataError(f"{path}: line {lineno} has {len(f)} fields, not 17 or 18 (KITTI "
                        "tracking format).")
    try:
        frame, track = int(f[0]), int(f[1])
        h, w, length, x, y, z, ry = (float(v) for v in f[10:17])
        score = float(f[17]) if len(f) == 18 else 1.0
    except ValueError:
        raise DataError(f"{path}: line {lineno} has a non-numeric field.") from None
    if f[2].lower() not in CAR_TYPES:
        return None
    centre_cam = np.array([x, y - h / 2.0, z, 1.0])  # camera y points down: up by half h
    centre = (velo_from_cam @ centre_cam)[:3]
    fwd_cam = np.array([np.cos(ry), 0.0, -np.sin(ry)])  # heading of ry in the camera x-z plane
    fwd = velo_from_cam[:3, :3] @ fwd_cam
    box = CarBox(centre, np.array([length, w, h]), float(np.arctan2(fwd[1], fwd[0])))
    return Detection(frame, track, box, score)


def read_detections(path: Path, tr_cam_from_velo: np.ndarray) -> list[Detection]:
    """The car/van boxes of a KITTI tracking file, in each frame's LiDAR frame."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: detections file does not exist.")
    velo_from_cam = np.linalg.inv(np.asarray(tr_cam_from_velo, dtype=np.float64))
    dets = []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            det = _parse_line(line, lineno, path, velo_from_cam)
            if det is not None:
                dets.append(det)
    return dets


def _to_world(box: CarBox, pose: np.ndarray) -> CarBox:
    fwd = pose[:3, :3] @ np.array([np.cos(box.yaw), np.sin(box.yaw), 0.0])
    return CarBox(pose[:3, :3] @ box.center + pose[:3, 3], box.size,
                  float(np.arctan2(fwd[1], fwd[0])))


def observations_from_detections(dataset, dets: list[Detection], min_score: float = 0.0,
                                 margin_m: float = 0.15) -> list[CarObservation]:
    """One observation per track: its merged world box and the points inside it."""
    tracks: dict[int, list[tuple[int, CarBox]]] = {}
    for d in dets:
        if d.score >= min_score and 0 <= d.frame < len(dataset):
            world_box = _to_world(d.box, dataset.poses[d.frame])
            tracks.setdefault(d.track_id, []).append((d.frame, world_box))
    boxes, by_frame = {}, {}
    for tid, items in sorted(tracks.items()):
        merged = [b for _, b in items]
        # Headings are merged modulo pi (a detector may flip them); the fit resolves the flip.
        yaw = 0.5 * float(np.angle(np.mean([np.exp(2j * b.yaw) for b in merged])))
        boxes[tid] = CarBox(np.mean([b.center for b in merged], axis=0),
                            np.median([b.size for b in merged], axis=0), yaw)
        for frame in {f for f, _ in items}:
            by_frame.setdefault(frame, []).append(tid)
    parts: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {tid: [] for tid in boxes}
    for frame in sorted(by_frame):  # each scan is read once, however many tracks it holds
        scan = dataset[frame]
        world = scan.points_world()
        for tid in by_frame[frame]:
            box = boxes[tid]
            bottom = box.center[2] - box.size[2] / 2.0
            inside = box.contains(world, margin_m) & (world[:, 2] > bottom + 0.05)  # not ground
            parts[tid].append((world[inside],
                               np.broadcast_to(scan.pose[:3, 3], (int(inside.sum()), 3))))
    return [CarObservation(tid, np.concatenate([p for p, _ in parts[tid]]),
                           np.concatenate([o for _, o in parts[tid]]), boxes[tid])
            for tid in boxes]
