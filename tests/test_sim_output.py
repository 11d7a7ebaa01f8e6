"""The tiny simulated city as written to disk: SemanticKITTI files and the exact ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from plyfile import PlyData

from panomap.io import open_dataset
from panomap.io.labels import is_moving, unknown_raw_ids
from panomap.io.semantic_kitti import SemanticKittiSequence
from panomap.sim import get_preset, plan
from panomap.sim.trajectory import SENSOR_HEIGHT_M


def _labels(root: Path) -> list[np.ndarray]:
    files = sorted((root / "sequences" / "00" / "labels").glob("*.label"))
    return [np.fromfile(f, dtype=np.uint32) for f in files]


def test_counts_and_sizes_are_consistent(tiny_city: Path):
    seq = tiny_city / "sequences" / "00"
    bins = sorted((seq / "velodyne").glob("*.bin"))
    labels = sorted((seq / "labels").glob("*.label"))
    assert len(bins) == len(labels) == 10
    assert [b.stem for b in bins] == [f"{i:06d}" for i in range(10)]
    assert len((seq / "poses.txt").read_text().splitlines()) == 10
    assert len((seq / "times.txt").read_text().splitlines()) == 10
    for b, lab in zip(bins, labels, strict=True):
        n = b.stat().st_size // 16
        assert b.stat().st_size == 16 * n and lab.stat().st_size == 4 * n
        assert 50_000 < n < 64 * 2048
    meta = json.loads((tiny_city / "ground_truth" / "sim.json").read_text())
    assert meta["num_scans"] == 10
    total = sum(b.stat().st_size // 16 for b in bins)
    assert sum(meta["class_histogram"].values()) == total


def test_reads_back_through_the_io_reader(tiny_city: Path):
    ds = open_dataset(tiny_city, sequence="00")
    assert len(ds) == 10 and ds.num_labelled() == 10
    scan = ds[3]
    raw = np.fromfile(tiny_city / "sequences" / "00" / "velodyne" / "000003.bin", np.float32)
    assert np.array_equal(scan.points, raw.reshape(-1, 4)[:, :3])
    assert scan.has_labels and len(scan.semantic) == len(scan.points)
    ranges = np.linalg.norm(scan.points, axis=1)
    assert ranges.min() >= 0.45 and ranges.max() <= 80.1


def test_every_raw_label_is_known_and_the_histogram_is_rich(tiny_city: Path):
    labels = np.concatenate(_labels(tiny_city))
    semantic = labels & 0xFFFF
    assert unknown_raw_ids(semantic).size == 0
    classes = set(np.unique(semantic).tolist())
    assert len(classes) >= 12
    assert {252, 254, 10, 40, 48, 50, 60, 70, 71, 80, 81} <= classes
    mesh = PlyData.read(str(tiny_city / "ground_truth" / "mesh.ply"))
    assert unknown_raw_ids(np.asarray(mesh["face"]["semantic_raw"])).size == 0
    pts = PlyData.read(str(tiny_city / "ground_truth" / "points.ply"))["vertex"]
    gt_sem = np.asarray(pts["semantic_raw"])
    assert unknown_raw_ids(gt_sem).size == 0
    assert not is_moving(gt_sem).any()  # the ground truth holds static geometry only
    assert len(gt_sem) > 50_000


def test_ground_truth_points_are_voxel_downsampled_static_hits(tiny_city: Path):
    v = PlyData.read(str(tiny_city / "ground_truth" / "points.ply"))["vertex"]
    xyz = np.stack([v["x"], v["y"], v["z"]], 1).astype(np.float64)
    keys = np.floor(xyz / 0.05).astype(np.int64)
    # One point per 5 cm voxel. Walls at multiples of 5 cm put hits right on voxel borders, where
    # the float32 storage can move a point into the next voxel, so allow a few duplicates.
    assert len(np.unique(keys, axis=0)) > 0.99 * len(keys)
    # Each noisy scan point lies within a few noise sigmas of the noise-free surface set.
    from scipy.spatial import cKDTree

    scan = open_dataset(tiny_city)[5]
    static = ~is_moving(scan.semantic)
    d, _ = cKDTree(xyz).query(scan.points_world()[static][::20])
    assert np.median(d) < 0.06


def test_instance_ids_match_instances_json(tiny_city: Path):
    gt = tiny_city / "ground_truth"
    entries = json.loads((gt / "instances.json").read_text())
    ids = [e["instance_id"] for e in entries]
    assert len(ids) == len(set(ids)) >= 3
    for e in entries:
        assert set(e) >= {"instance_id", "center_m", "size_m", "yaw_rad", "car_type", "car_seed",
                          "mesh"}
        assert (gt / e["mesh"]).is_file()
    face = PlyData.read(str(gt / "mesh.ply"))["face"]
    car_faces = np.asarray(face["semantic_raw"]) == 10
    assert set(np.unique(np.asarray(face["instance"])[car_faces]).tolist()) == set(ids)
    by_id = {e["instance_id"]: e for e in entries}
    seen = set()
    for lab in _labels(tiny_city):
        sem, inst = lab & 0xFFFF, lab >> 16
        assert set(np.unique(inst[sem == 10]).tolist()) <= set(ids)
        assert not set(np.unique(inst[sem == 252]).tolist()) & set(ids)
        seen |= set(np.unique(inst[sem == 10]).tolist())
    assert seen, "no parked car was scanned"
    # Car points of one instance lie in that instance's oriented box.
    ds = open_dataset(tiny_city)
    scan = ds[0]
    for iid in np.unique(scan.instance[scan.semantic == 10]):
        e = by_id[int(iid)]
        p = scan.points_world()[(scan.semantic == 10) & (scan.instance == iid)] - e["center_m"]
        c, s = np.cos(-e["yaw_rad"]), np.sin(-e["yaw_rad"])
        local = np.c_[c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]]
        assert np.all(np.abs(local) <= np.asarray(e["size_m"]) / 2 + 0.1)


def test_poses_compose_back_to_the_simulated_sensor_positions(tiny_city: Path):
    _, poses, _, _ = plan(get_preset("tiny"), 1)
    seq = SemanticKittiSequence(tiny_city)
    assert np.allclose(seq.poses, poses, atol=1e-6)
    tr = seq.tr_cam_from_velo
    cam = np.loadtxt(tiny_city / "sequences" / "00" / "poses.txt").reshape(-1, 3, 4)
    assert np.allclose(cam, (tr @ poses @ np.linalg.inv(tr))[:, :3], atol=1e-6)
    assert not np.allclose(tr, np.eye(4))  # a real velodyne -> camera rotation
    step = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    assert np.all((step > 0.59) & (step < 1.01))
    # Sensor frames are proper rotations.
    r = poses[:, :3, :3]
    assert np.allclose(r @ r.transpose(0, 2, 1), np.eye(3), atol=1e-9)


def test_sensor_sits_173cm_above_a_ground_that_is_not_flat(tiny_city: Path):
    layout, poses, _, _ = plan(get_preset("tiny"), 1)
    net = layout.net
    xy = poses[:, :2, 3]
    assert np.allclose(poses[:, 2, 3] - net.road_height(xy[:, 0], xy[:, 1]), SENSOR_HEIGHT_M)
    scan = open_dataset(tiny_city)[0]
    road = scan.points_world()[scan.semantic == 40]
    # Camber and slope: a plane fit leaves centimetre-level structure, and the crown is higher.
    a = np.c_[road[:, :2], np.ones(len(road))]
    coef, *_ = np.linalg.lstsq(a, road[:, 2], rcond=None)
    assert np.std(road[:, 2] - a @ coef) > 0.02
    gx, gy = np.meshgrid(np.linspace(-15, 15, 31), np.linspace(-15, 15, 31))
    assert np.ptp(net.surface_height(gx, gy)) > 0.2


def test_moving_objects_move_between_scans(tiny_city: Path):
    layout, _, cars, people = plan(get_preset("tiny"), 1)
    for mover in [*cars, *people]:
        a, b = mover.mesh(layout.net, 0), mover.mesh(layout.net, 6)
        if a is not None and b is not None:
            assert np.linalg.norm(a.vertices.mean(0) - b.vertices.mean(0)) > 0.5
    ds = open_dataset(tiny_city)
    first, last = ds[0], ds[9]
    moved = 0
    for iid in np.unique(first.instance[is_moving(first.semantic)]):
        m0 = (first.instance == iid) & is_moving(first.semantic)
        m1 = (last.instance == iid) & is_moving(last.semantic)
        if m0.sum() > 30 and m1.sum() > 30:
            c0 = first.points_world()[m0].mean(0)
            c1 = last.points_world()[m1].mean(0)
            moved += np.linalg.norm(c1 - c0) > 1.0
    assert moved >= 1
