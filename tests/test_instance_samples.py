"""SDF samples for the prior: exact signs and distances on a box, robust signs with a hole."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from panomap.instance.sdf_samples import (
    NEAR_SIGMAS,
    UNIT_EXTENT,
    build_cache,
    normalise_mesh,
    sdf_samples,
    signed_distance,
)


def test_box_signs_and_distances_are_exact() -> None:
    box = trimesh.creation.box(extents=(0.8, 0.4, 0.2))
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [0.5, 0.0, 0.0], [0.3, 0.1, 0.05],
                    [0.5, 0.3, 0.0]])
    expect = [-0.1, 0.2, 0.1, -0.05, np.hypot(0.1, 0.1)]
    assert signed_distance(box, pts) == pytest.approx(expect, abs=1e-6)


def test_sign_survives_a_hole_in_the_mesh() -> None:
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    holed = trimesh.Trimesh(box.vertices, box.faces[1:], process=False)  # half a side missing
    assert not holed.is_watertight
    rng = np.random.default_rng(0)
    inside = rng.uniform(-0.3, 0.3, size=(200, 3))
    outside = rng.uniform(-0.4, 0.4, size=(200, 3)) + np.array([1.0, 0.0, 0.0])
    assert np.all(signed_distance(holed, inside) < 0)
    assert np.all(signed_distance(holed, outside) > 0)


def test_samples_follow_the_recipe_and_the_cache_resumes(tmp_path) -> None:
    mesh = trimesh.creation.box(extents=(4.0, 2.0, 1.5))
    mesh.apply_translation([3.0, -1.0, 0.75])
    norm, centre, scale = normalise_mesh(mesh)
    assert np.allclose(centre, [3.0, -1.0, 0.75])
    assert np.max(norm.extents) == pytest.approx(UNIT_EXTENT)
    s = sdf_samples(norm, 4000, seed=0)
    assert s.shape == (4000, 4) and np.all(np.abs(s[:, :3]) <= 0.5)
    truth = signed_distance(norm, s[:, :3].astype(np.float64))
    assert np.allclose(s[:, 3], truth)
    near = np.abs(s[:, 3]) < 3 * NEAR_SIGMAS[0]
    assert 0.8 < near.mean() < 0.97  # ~90 % near the surface, the rest uniform
    paths = build_cache([("box", mesh)], tmp_path, 2000, progress=False)
    stamp = paths[0].stat().st_mtime_ns
    again = build_cache([("box", mesh)], tmp_path, 2000, progress=False)
    assert again == paths and paths[0].stat().st_mtime_ns == stamp


def test_an_unreadable_cache_file_is_sampled_again(tmp_path) -> None:
    (tmp_path / "box.npy").write_bytes(b"not an npy file")
    mesh = trimesh.creation.box(extents=(4.0, 2.0, 1.5))
    paths = build_cache([("box", mesh)], tmp_path, 1000, progress=False)
    assert np.load(paths[0]).shape == (1000, 4)
