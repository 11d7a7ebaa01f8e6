"""``panomap instances`` on the tiny city: cars completed, panoptic PLY ids match instances.json."""

from __future__ import annotations

import json

import numpy as np
import torch

from panomap.cli import main
from panomap.config import config_from_dict
from panomap.instance.panoptic import CAR_TRAIN_ID, read_panoptic_ply
from panomap.io.labels import to_train_ids, train_colors
from panomap.mesh.ply import write_semantic_ply
from panomap.run import Run


def _scene_mesh_from_ground_truth(gt_dir, out_path) -> tuple[int, int]:
    """Stand in for a scene-map mesh: the true static mesh, parked cars included."""
    from plyfile import PlyData

    ply = PlyData.read(str(gt_dir / "mesh.ply"))
    v, f = ply["vertex"].data, ply["face"].data
    verts = np.stack([v["x"], v["y"], v["z"]], axis=1)
    faces = np.vstack(f["vertex_indices"])
    vsem = np.zeros(len(verts), dtype=np.int64)
    vsem[faces.reshape(-1)] = np.repeat(to_train_ids(f["semantic_raw"]), 3)
    write_semantic_ply(out_path, verts, faces, train_colors(vsem), vsem)
    return len(faces), int(np.sum(f["semantic_raw"] == 10))


def test_instances_command_writes_a_panoptic_map(tiny_city, tmp_path) -> None:
    # The run records its data and config, so `instances RUN` needs nothing else, and it runs
    # with the run's train.num_threads, not torch's default.
    # Five Adam steps make rough cars: the residual threshold is raised so that every car is
    # pasted and replaces its scene faces (the threshold's fallback has its own test below).
    fast = {"instance": {"fit_iterations": 5, "fit_max_points": 300, "grid_resolution": 32,
                         "min_points": 100, "max_fit_residual_m": 10.0},
            "train": {"num_threads": 1}}
    run = Run.create(tmp_path / "run", config_from_dict(fast), data=tiny_city).root
    num_scene, num_car = _scene_mesh_from_ground_truth(tiny_city / "ground_truth",
                                                    run / "mesh" / "scene.ply")
    torch.set_num_threads(2)
    try:
        main(["instances", str(run)])
    except SystemExit as err:
        assert err.code in (0, None)
    assert torch.get_num_threads() == 1
    done = json.loads((run / "instances" / "instances.json").read_text())
    truth = {g["instance_id"]: g for g in
             json.loads((tiny_city / "ground_truth" / "instances.json").read_text())}
    ids = [c["instance_id"] for c in done["cars"]]
    assert ids, "the tiny city should have at least one car seen with >= 100 points"
    assert set(ids) <= set(truth)
    for c in done["cars"]:
        assert c["num_points"] >= 100
        assert c["completion"] == "prior" and c["residual_m"] > 0.0
        assert (run / "instances" / c["mesh"]).is_file()
        # The box found from the labels is where the true car is.
        true_centre = truth[c["instance_id"]]["center_m"]
        assert np.linalg.norm(np.subtract(c["center_m"], true_centre)) < 0.5
    pan = read_panoptic_ply(run / "mesh" / "panoptic.ply")
    cars = pan.face_instance > 0
    assert set(np.unique(pan.face_instance[cars])) == set(ids)
    assert np.all(pan.face_semantic[cars] == CAR_TRAIN_ID)
    # The scene's own faces of the completed cars were replaced, the rest of the scene kept.
    stuff = ~cars
    # What goes is (about) the parked cars' faces; the road under them and the rest stay.
    assert num_scene > stuff.sum() > num_scene - num_car - 0.02 * num_scene
    for iid in ids:
        t = truth[iid]
        c, s = np.cos(t["yaw_rad"]), np.sin(t["yaw_rad"])
        centroids = pan.vertices[pan.faces[stuff]].mean(axis=1) - t["center_m"]
        local = centroids[:, :2] @ np.array([[c, -s], [s, c]])
        inside = np.all(np.abs(local) < np.array(t["size_m"][:2]) / 2 - 0.1, axis=1)
        inside &= np.abs(centroids[:, 2]) < t["size_m"][2] / 2 - 0.1
        assert not np.any(inside), f"scene faces of car {iid} were not replaced"
    # eval-instances scores the completions (and the fast baselines) against the true meshes.
    try:
        main(["eval-instances", str(run),
              "--methods", "prior,poisson,bpa,scene", "--num-points", "3000", "--render",
              "--config", str(run / "config.yaml")])
    except SystemExit as err:
        assert err.code in (0, None)
    report = json.loads((run / "instances" / "eval.json").read_text())
    assert [c["instance_id"] for c in report["cars"]] == ids
    assert all((run / "instances" / "compare" / f"{i}.png").stat().st_size > 1000 for i in ids)
    prior_cd = report["mean_own"]["prior"]["chamfer_l1_m"]
    assert 0.0 < prior_cd < 0.5
    for c in report["cars"]:
        m = c["methods"]["prior"]
        assert 0.0 <= m["f_0.05"] <= m["f_0.1"] <= 1.0
    # render draws both meshes with a legend and a scale bar.
    for argv, png in ((["render", str(run)], "render_scene.png"),
                      (["render", str(run), "--panoptic"], "render_panoptic.png")):
        try:
            main(argv)
        except SystemExit as err:
            assert err.code in (0, None)
        assert 5_000 < (run / png).stat().st_size < 400_000


def test_a_car_the_prior_does_not_fit_keeps_the_scene_faces_and_is_marked(tmp_path) -> None:
    import trimesh

    from panomap.config import InstanceConfig
    from panomap.instance.box import CarBox
    from panomap.instance.extract import CarObservation
    from panomap.instance.panoptic import merge_cars
    from panomap.instance.pipeline import complete_cars, resolve_prior
    from panomap.instance.prior import CarPrior

    torch.set_num_threads(1)
    # Not a car: the points of a 4 m x 2 m wall, 1.5 m high, in a car-sized box.
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(-2, 2, 600), np.zeros(600), rng.uniform(0.1, 1.5, 600)]
    box = CarBox(np.array([0.0, 0.4, 0.75]), np.array([4.0, 1.8, 1.5]), 0.0)
    car = CarObservation(7, pts, np.tile([0.0, -6.0, 1.7], (600, 1)), box)
    prior = CarPrior.load(resolve_prior("priors/car.pt"))
    fast = dict(fit_iterations=10, fit_max_points=300, grid_resolution=32)
    records, items, failed, seconds = complete_cars([car], prior, InstanceConfig(
        **fast, max_fit_residual_m=0.01), tmp_path, progress=False)
    assert not failed and records[0]["completion"] == "scene"
    assert list(seconds) == [7] and seconds[7] > 0  # each fit's CPU seconds, for the summary
    assert records[0]["residual_m"] > 0.01 and items[0][1] is None
    kept, _, _, _ = complete_cars([car], prior, InstanceConfig(**fast, max_fit_residual_m=10.0),
                               tmp_path, progress=False)
    assert kept[0]["completion"] == "prior"
    # In the map the scene's car faces stay and take the instance id; the road stays stuff.
    scene_car = trimesh.creation.box((3.8, 1.6, 1.2))
    scene_car.apply_translation([0.0, 0.4, 0.75])
    road = trimesh.creation.box((20.0, 20.0, 0.1))
    road.apply_translation([0.0, 0.0, -0.05])
    both = trimesh.util.concatenate([scene_car, road])
    sem = np.r_[np.full(len(scene_car.faces), CAR_TRAIN_ID), np.full(len(road.faces), 0)]
    pan = merge_cars(np.asarray(both.vertices), np.asarray(both.faces), sem, items)
    assert len(pan.faces) == len(both.faces)
    assert np.all(pan.face_instance[: len(scene_car.faces)] == 7)
    assert np.all(pan.face_instance[len(scene_car.faces):] == 0)
