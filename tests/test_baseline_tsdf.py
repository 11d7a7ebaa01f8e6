"""The TSDF baseline: cube-map depth faces and Open3D VoxelBlockGrid fusion of a ray-cast street."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
import trimesh

from panomap.baseline.cubemap import FACE_ROTATIONS, cube_faces, depth_face, intrinsic_matrix
from panomap.baseline.tsdf import run_tsdf
from panomap.config import DataConfig
from panomap.eval.metrics import reconstruction_metrics
from panomap.io.base import Scan
from panomap.mesh.sample import sample_mesh_points

ROAD, BUILDING, MOVING_CAR = 40, 50, 252


def _street() -> list[tuple[trimesh.Trimesh, int]]:
    ground = trimesh.creation.box(extents=(60, 40, 1.0))
    ground.apply_translation((0, 0, -0.5))
    house = trimesh.creation.box(extents=(10, 6, 6))
    house.apply_translation((5, 9, 3))
    car = trimesh.creation.box(extents=(4, 2, 1.5))
    car.apply_translation((6, -4, 0.75))
    return [(ground, ROAD), (house, BUILDING), (car, MOVING_CAR)]


def _scans(parts, xs=(-6.0, 0.0, 6.0)) -> list[Scan]:
    """A 32-beam LiDAR cast with Open3D at 1.8 m height along x."""
    scene = o3d.t.geometry.RaycastingScene()
    ids = []
    for mesh, label in parts:
        tm = o3d.t.geometry.TriangleMesh.from_legacy(o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(mesh.vertices), o3d.utility.Vector3iVector(mesh.faces)))
        scene.add_triangles(tm)
        ids.append(label)
    el = np.deg2rad(np.linspace(-25, 3, 32))
    az = np.deg2rad(np.arange(0, 360, 0.4))
    e, a = np.meshgrid(el, az, indexing="ij")
    dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    scans = []
    for i, x in enumerate(xs):
        origin = np.array([x, 0.0, 1.8])
        rays = np.hstack([np.tile(origin, (len(dirs), 1)), dirs]).astype(np.float32)
        hit = scene.cast_rays(o3d.core.Tensor(rays))
        t = hit["t_hit"].numpy()
        ok = np.isfinite(t) & (t < 50)
        pts = (dirs[ok] * t[ok, None]).astype(np.float32)
        sem = np.array(ids, dtype=np.uint16)[hit["geometry_ids"].numpy()[ok]]
        pose = np.eye(4)
        pose[:3, 3] = origin
        scans.append(Scan(i, pts, np.zeros(len(pts), np.float32), pose, sem))
    return scans


def test_cube_face_puts_a_point_at_its_pixel_with_its_depth():
    w = 64
    # A point 10 m ahead and 2 m left of the sensor lands left of the forward face's centre.
    img = depth_face(np.array([[10.0, 2.0, 0.0], [20.0, 4.0, 0.0]]), FACE_ROTATIONS[0], w)
    k = intrinsic_matrix(w)
    u = int(np.round(k[0, 0] * -2.0 / 10.0 + k[0, 2]))
    v = int(np.round(k[1, 2]))
    assert img[v, u] == pytest.approx(10.0)  # z-buffer keeps the nearer of the two
    assert np.count_nonzero(img) == 1
    # Every direction falls on exactly one face.
    dirs = np.random.default_rng(0).normal(size=(5000, 3))
    seen = sum(np.count_nonzero(f.depth_m) for f in cube_faces(dirs * 5, 512))
    assert seen > 0.97 * len(dirs)


def test_tsdf_fuses_the_static_street_and_drops_the_moving_car():
    parts = _street()
    scans = _scans(parts)
    res = run_tsdf(scans, DataConfig(max_range_m=40.0), keyframe_every=1, voxel_m=0.2,
                   face_px=256, fill_px=2, progress=False)
    assert res.num_keyframes == 3 and len(res.faces) > 1000
    assert res.memory_bytes == res.num_blocks * 8**3 * 8 > 0
    # Against the static returns themselves (what the sensor saw): a close, fairly full surface.
    hits = np.concatenate([s.points_world()[s.semantic != MOVING_CAR] for s in scans])
    m = reconstruction_metrics(res.vertices, hits, threshold_m=0.3)
    assert m["precision"] > 0.85 and m["recall"] > 0.7
    house = parts[1][0]
    facade = sample_mesh_points(house, 20000)
    facade = facade[(facade[:, 1] < 6.01) & (facade[:, 2] < 2.0)]  # the street side in view
    assert reconstruction_metrics(res.vertices, facade, threshold_m=0.3)["recall"] > 0.8
    car_box = (np.abs(res.vertices[:, 0] - 6) < 1.8) & (np.abs(res.vertices[:, 1] + 4) < 0.8)
    assert not np.any(car_box & (res.vertices[:, 2] > 0.4))  # no surface where the car drove
    assert set(np.unique(res.label_ids)) == {9, 13}  # road and building, no car


def test_the_tsdf_mesh_repeats_byte_for_byte():
    """Open3D meshes on several threads; the sorted mesh must not depend on their timing."""
    scans = _scans(_street())
    a, b = (run_tsdf(scans, DataConfig(), keyframe_every=1, progress=False) for _ in range(2))
    assert len(a.faces) > 1000
    assert a.vertices.tobytes() == b.vertices.tobytes() and a.faces.tobytes() == b.faces.tobytes()


def test_canonical_mesh_keeps_the_triangles_and_their_winding():
    from panomap.baseline.tsdf import canonical_mesh

    box = trimesh.creation.box()
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(box.vertices))
    inv = np.argsort(perm)
    shuffled_v, shuffled_f = box.vertices[perm], inv[box.faces][rng.permutation(len(box.faces))]
    v1, f1 = canonical_mesh(box.vertices, box.faces)
    v2, f2 = canonical_mesh(shuffled_v, shuffled_f)
    assert np.array_equal(v1, v2) and np.array_equal(f1, f2)
    normals = trimesh.Trimesh(v1, f1, process=False).face_normals
    assert trimesh.Trimesh(v1, f1, process=False).is_watertight
    assert np.allclose(np.sort(normals, axis=0), np.sort(box.face_normals, axis=0))
