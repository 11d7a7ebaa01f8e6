"""Determinism: the same seed and thread count give byte-identical scene weights and meshes.

Two runs of the tiny city with the same config, one after the other in this process, must
write the same ``scene_model.safetensors`` and ``mesh/scene.ply`` bytes. (Open3D's Poisson, used
only by the instance baselines in ``eval-instances``, is not deterministic across thread counts
and is not part of this check.)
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
