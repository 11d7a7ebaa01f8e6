"""Uniting a completion with the observations: the free-space test, the mirror, the union."""

from __future__ import annotations

import numpy as np
import trimesh

from panomap.instance.box import CarBox
from panomap.instance.union import mirrored, seen_through, union_mesh

BOX = CarBox(np.zeros(3), np.array([2.0, 2.0, 2.0]), 0.0)


def _wall(y: float, n: int = 41) -> np.ndarray:
    """Points on the plane at ``y`` covering x, z in [-1.2, 1.2]."""
    x, z = np.meshgrid(np.linspace(-1.2, 1.2, n), np.linspace(-1.2, 1.2, n))
    return np.stack([x.ravel(), np.full(x.size, y), z.ravel()], axis=1)


def test_seen_through_marks_points_in_front_of_a_hit_only() -> None:
    hits = np.array([[10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    origins = np.zeros((2, 3))
    query = np.array([[5.0, 0.0, 0.0], [9.95, 0.0, 0.0], [12.0, 0.0, 0.0], [5.0, 5.0, 0.0],
                      [0.0, 3.0, 0.0]])
    got = seen_through(query, hits, origins, margin_m=0.1)
    assert got.tolist() == [True, False, False, False, True]


def test_mirrored_reflects_in_the_box_centre_plane() -> None:
    box = CarBox(np.array([5.0, 2.0, 1.0]), np.array([4.0, 2.0, 1.5]), np.pi / 2)
    # The box faces +y, so its left-right axis is world x: x mirrors about 5.
    got = mirrored(box, np.array([[6.0, 3.0, 0.5]]))
    assert np.allclose(got, [[4.0, 3.0, 0.5]])


def test_union_replaces_observed_faces_and_carves_free_space() -> None:
    prior = trimesh.creation.box((2.0, 2.0, 2.0)).subdivide().subdivide()
    # A lid the car does not have: 0.5 m above the box, inside what the sensor saw through.
    lid = trimesh.creation.box((1.0, 1.0, 0.02))
    lid.apply_translation([0.0, 0.0, 1.5])
    prior = trimesh.util.concatenate([prior, lid])
    pts = _wall(-1.1)
    origins = np.tile([0.0, -6.0, 0.0], (len(pts), 1))
    # Rays from high up through the lid's place to a hit on the top of the box.
    top = np.array([[x, y, 1.0] for x in np.linspace(-0.6, 0.6, 25)
                    for y in np.linspace(-0.6, 0.6, 25)])
    top_org = np.tile([0.0, 0.0, 8.0], (len(top), 1))
    out = union_mesh(prior, np.concatenate([pts, top]), np.concatenate([origins, top_org]), BOX,
                     radius_m=0.15)
    c = out.triangles_center
    assert not np.any(c[:, 2] > 1.3)  # the lid was carved
    on_sides = np.abs(c[:, 1]) > 0.95
    assert on_sides.any()
    # The sides are the observed plane and its mirror image, not the prior's faces at |y| = 1.
    assert np.all(np.abs(np.abs(c[on_sides & (np.abs(c[:, 2]) < 0.8), 1]) - 1.1) < 0.03)
