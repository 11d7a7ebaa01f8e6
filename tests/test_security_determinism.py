"""Determinism: the same seed and thread count give byte-identical scene weights and meshes.

Two runs of the tiny city with the same config, one after the other in this process, must
write the same ``scene_model.safetensors`` and ``mesh/scene.ply`` bytes. Open3D's Poisson, used
only by the instance baselines in ``eval-instances``, repeats because it runs on one thread.
"""

from __future__ import annotations

import torch

from panomap.config import load_config, with_assignments
from panomap.run import Run

FAST = ["train.iterations_per_keyframe=2", "train.final_iterations=10", "train.num_threads=1",
        "mesh.resolution_m=0.5"]


def _run(root, data) -> Run:
    cfg = with_assignments(load_config("cpu"), FAST)
    run = Run.create(root, cfg, data)
    run.train(progress=False)
    run.mesh(progress=False)
    return run


def test_same_seed_and_threads_give_the_same_bytes(tiny_city, tmp_path):
    threads = torch.get_num_threads()
    try:
        a, b = _run(tmp_path / "a", tiny_city), _run(tmp_path / "b", tiny_city)
    finally:
        torch.set_num_threads(threads)
    assert a.scene_model.read_bytes() == b.scene_model.read_bytes()
    assert a.mesh_path.read_bytes() == b.mesh_path.read_bytes()
    other = with_assignments(load_config("cpu"), [*FAST, "train.seed=1"])
    c = Run.create(tmp_path / "c", other, tiny_city)
    c.train(progress=False)
    torch.set_num_threads(threads)
    assert c.scene_model.read_bytes() != a.scene_model.read_bytes()  # the seed does matter


def test_the_poisson_baseline_repeats():
    # With Open3D's default thread count, 4 of 4 Poisson runs gave different meshes and one
    # run of the suite died of a segfault inside it (benchmarks/mesher_repeat.py, BENCHMARKS.md).
    import numpy as np
    import trimesh

    from panomap.instance.baselines import poisson_mesh

    half = np.array([2.1, 0.9, 0.75])

    class Box:
        def contains(self, v, margin):
            return np.all(np.abs(v) < half + margin, axis=1)

    pts = np.asarray(trimesh.sample.sample_surface(trimesh.creation.box(extents=2 * half), 6000,
                                                   seed=1)[0])
    pts = pts[pts[:, 1] < 0.5]
    origins = np.tile([0.0, -8.0, 1.0], (len(pts), 1))
    a, b = (poisson_mesh(pts, origins, Box()) for _ in range(2))
    assert len(a.faces) > 1000
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
