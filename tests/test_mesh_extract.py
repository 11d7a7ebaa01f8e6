"""The anisotropic grid of eqs. (16)-(17) and coarse-to-fine vs dense marching cubes."""

from __future__ import annotations

import numpy as np
import pytest
from skimage.measure import marching_cubes

from panomap.eval.metrics import reconstruction_metrics
from panomap.mesh.extract import extract_mesh, weld
from panomap.mesh.grid import paper_grid, scene_grid


def street_sdf(x: np.ndarray) -> np.ndarray:
    """Ground plane z=0, a box 'building' and a thin pole: exact SDF of their union."""
    c, h = np.array([5.0, 3.0, 1.5]), np.array([2.0, 1.0, 1.5])
    q = np.abs(x - c) - h
    box = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)
    pole = np.maximum(np.linalg.norm(x[:, :2] - [-5, -4], axis=1) - 0.15, x[:, 2] - 6)
    return np.minimum(np.minimum(x[:, 2], box), pole)


def _sorted_rows(v: np.ndarray) -> np.ndarray:
    v = np.round(v, 6)
    return v[np.lexsort(v.T[::-1])]


def test_paper_grid_follows_eqs_16_and_17_on_a_flat_scene():
    # A 100 m cube whose map lies in z in [-2, 3]: N_z = 5/100 * N_x, Z_start = 48/100 * N_x.
    g = paper_grid(-50.0, 50.0, -2.0, 3.0, n_x=400)
    assert g.n_x == 400 and g.shape[:2] == (401, 401)
    assert g.n_z == 20 and g.shape[2] == 21
    assert g.z_start == 192
    assert g.step_m == pytest.approx(0.25)
    z = g.nodes(np.zeros(21), np.zeros(21), np.arange(21))[:, 2]
    assert z[0] == pytest.approx(-2.0) and z[-1] == pytest.approx(3.0)
    # Z_min off the lattice: Z_start is floored, and the slab still reaches Z_max.
    g = paper_grid(0.0, 10.0, 0.09, 0.21, n_x=100)
    z = g.nodes(np.zeros(g.shape[2]), np.zeros(g.shape[2]), np.arange(g.shape[2]))[:, 2]
    assert z[0] <= 0.09 and z[-1] >= 0.21


def test_flat_scene_mesh_is_the_plane_and_grid_skips_empty_height():
    g = scene_grid([-10, -10, -10], [10, 10, 10], z_min=0.0, z_max=0.0, resolution_m=0.5)
    assert g.shape[2] == 2 * 2 + 1  # the padded slab only, not the 41 nodes of the full cube
    r = extract_mesh(lambda x: x[:, 2] - 0.1, g, progress=False)
    assert len(r.faces) > 0
    np.testing.assert_allclose(r.vertices[:, 2], 0.1, atol=1e-5)
    assert r.vertices[:, 0].min() == pytest.approx(-10)
    assert r.vertices[:, 0].max() == pytest.approx(10)


def test_coarse_to_fine_gives_the_dense_surface_with_fewer_queries():
    g = scene_grid([-12, -10, -3], [12, 10, 10], -0.2, 6.2, 0.2)
    dense = extract_mesh(street_sdf, g, coarse_to_fine=False, tile_cells=64, progress=False)
    c2f = extract_mesh(street_sdf, g, coarse_to_fine=True, tile_cells=64, progress=False)
    assert len(dense.faces) == len(c2f.faces) > 1000
    np.testing.assert_array_equal(_sorted_rows(dense.vertices), _sorted_rows(c2f.vertices))
    assert c2f.num_queries < dense.num_queries / 3
    # The thin pole (0.3 m wide, narrower than the 1.6 m coarse cells) survives coarse-to-fine.
    near_pole = np.linalg.norm(c2f.vertices[:, :2] - [-5, -4], axis=1) < 0.3
    assert c2f.vertices[near_pole, 2].max() > 5.5


def test_tiles_weld_into_the_same_mesh_as_one_marching_cubes_call():
    g = scene_grid([-4, -4, -4], [4, 4, 4], -4, 4, 0.25, pad_nodes=0)
    sphere = lambda x: np.linalg.norm(x, axis=1) - 3.0  # noqa: E731
    tiled = extract_mesh(sphere, g, coarse_to_fine=True, tile_cells=8, progress=False)
    i, j, k = np.meshgrid(*[np.arange(n) for n in g.shape], indexing="ij")
    vol = sphere(g.nodes(i.ravel(), j.ravel(), k.ravel())).reshape(g.shape)
    v, f, _, _ = marching_cubes(vol, 0.0, allow_degenerate=False)
    ref_v, ref_f = weld(g.origin_m + v * g.step_m, f)  # the same welding as the tiles get
    assert len(tiled.faces) == len(ref_f)
    assert len(tiled.vertices) == len(ref_v)
    m = reconstruction_metrics(tiled.vertices, g.origin_m + v * g.step_m, threshold_m=1e-4)
    assert m["chamfer_l1_m"] < 1e-6
    radius = np.linalg.norm(tiled.vertices, axis=1)
    np.testing.assert_allclose(radius, 3.0, atol=0.02)


def test_map_mask_drops_unobserved_blobs_in_both_modes_alike():
    from panomap.mesh.mask import MapMask

    def sdf(x):  # the street plus a free-space blob 'the sensor never saw' at (-8, 6, 3)
        return np.minimum(street_sdf(x), np.linalg.norm(x - [-8.0, 6.0, 3.0], axis=1) - 1.0)

    g = scene_grid([-12, -10, -3], [12, 10, 10], -0.2, 6.2, 0.2)
    rng = np.random.default_rng(0)
    seen = rng.uniform([-12, -10, 0], [12, 10, 0], size=(20000, 3))  # the observed ground
    mask = MapMask(seen, 0.5)
    c2f = extract_mesh(sdf, g, coarse_to_fine=True, tile_cells=64, progress=False, mask=mask)
    dense = extract_mesh(sdf, g, coarse_to_fine=False, tile_cells=64, progress=False, mask=mask)
    np.testing.assert_array_equal(_sorted_rows(dense.vertices), _sorted_rows(c2f.vertices))
    assert np.linalg.norm(c2f.vertices - [-8, 6, 3], axis=1).min() > 1.5  # the blob is gone
    assert np.abs(c2f.vertices[:, 2]).max() < 0.5 + 0.2 * np.sqrt(3)  # only near the ground
    open_mesh = extract_mesh(sdf, g, coarse_to_fine=True, tile_cells=64, progress=False)
    assert np.linalg.norm(open_mesh.vertices - [-8, 6, 3], axis=1).min() < 1.01
