"""City layout and tiling: tiles reproduce the single-scene city, the ground is labelled right."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from panomap.sim import get_preset, plan
from panomap.sim.city import City
from panomap.sim.ground import ground_mesh
from panomap.sim.lidar import LidarModel
from panomap.sim.roads import CURB_M, LANE_W, PARK_OUTER, WALK_OUTER


def test_tiled_scene_casts_like_one_big_scene():
    preset = get_preset("tiny")
    layout, poses, _, _ = plan(preset, 1)
    lidar = LidarModel()
    dirs = lidar.directions().astype(np.float32)
    one = City(layout, preset.ground_cell_m)
    layout_tiled, _, _, _ = plan(replace(preset, tile_m=16.0), 1)
    tiled = City(layout_tiled, preset.ground_cell_m)
    assert tiled.num_tiles == 3 and one.num_tiles == 1
    origin = poses[0, :3, 3]
    world = dirs @ poses[0, :3, :3].T.astype(np.float32)
    a = one.scene_at(origin[:2], 100.0).cast(origin, world)
    b = tiled.scene_at(origin[:2], 100.0).cast(origin, world)
    hit = np.isfinite(a["t"]) & np.isfinite(b["t"])
    assert hit.mean() > 0.6 and np.array_equal(np.isfinite(a["t"]), np.isfinite(b["t"]))
    assert np.median(np.abs(a["t"][hit] - b["t"][hit])) < 1e-3
    assert (a["semantic"][hit] == b["semantic"][hit]).mean() > 0.995


def test_ground_zones_curbs_and_markings():
    layout, _, _, _ = plan(get_preset("tiny"), 1)
    net = layout.net  # one road each way, crossing at the origin
    mesh = ground_mesh(net, -20, 20, -20, 20, 0.8)
    centre = mesh.vertices[mesh.faces].mean(1)
    on_y_road = np.abs(centre[:, 1]) > WALK_OUTER + 1  # away from the crossing

    def labels_at(dx: float, tol: float = 0.3) -> set[int]:
        sel = on_y_road & (np.abs(np.abs(centre[:, 0]) - dx) < tol)
        return set(np.unique(mesh.semantic[sel]).tolist())

    assert labels_at(LANE_W - 0.225, tol=0.07) == {60}  # the edge line
    assert labels_at(LANE_W - 1.0) == {40}
    assert labels_at(LANE_W + 1.0) == {44}
    assert labels_at(PARK_OUTER + 1.0) == {48}
    assert labels_at(WALK_OUTER + 1.0) == {72}
    # The sidewalk stands a curb above the parking strip next to it.
    y = np.array([12.0])
    step = net.surface_height(np.array([PARK_OUTER + 0.05]), y) - net.surface_height(
        np.array([PARK_OUTER - 0.05]), y)
    assert abs(step[0] - CURB_M) < 0.01
    walls = np.abs(np.cross(mesh.vertices[mesh.faces[:, 1]] - mesh.vertices[mesh.faces[:, 0]],
                            mesh.vertices[mesh.faces[:, 2]] - mesh.vertices[mesh.faces[:, 0]])
                   [:, 2]) < 1e-9
    assert set(np.unique(mesh.semantic[walls]).tolist()) >= {48}


def test_layout_has_every_static_class_and_unique_parked_ids():
    layout, _, _, _ = plan(get_preset("tiny"), 1)
    city = City(layout, 0.8)
    labels = set()
    for _, mesh in city.iter_tiles():
        labels |= set(np.unique(mesh.semantic).tolist())
    assert {10, 40, 44, 48, 50, 51, 60, 70, 71, 72, 80, 81} <= labels
    ids = [c.instance_id for c in layout.parked]
    assert len(ids) == len(set(ids)) and min(ids) >= 1
    from panomap.sim.cars import HELDOUT_SEED_BASE

    assert all(c.car_seed >= HELDOUT_SEED_BASE for c in layout.parked)


def test_primitives_are_closed_and_face_outwards():
    import trimesh

    from panomap.sim import geometry as g

    parts = [g.box((1.0, 2.0), 0.5, (2.0, 3.0, 4.0), 50, yaw=0.3),
             g.cylinder((0.0, 0.0, 0.0), 1.0, 2.0, 71),
             g.blob((0.0, 0.0, 0.0), (1.0, 1.2, 0.8), 70, np.random.default_rng(0))]
    for m in parts:
        t = trimesh.Trimesh(m.vertices, m.faces, process=False)
        assert t.is_watertight and t.is_winding_consistent and t.volume > 0
    assert abs(trimesh.Trimesh(parts[0].vertices, parts[0].faces).volume - 24.0) < 1e-9
