"""Input trust at the edges: paths from a run folder or its JSON cannot move a writer (or a
reader) outside the folder, and a prior from a user path is checked before use."""

from __future__ import annotations

import json

import pytest
import torch

from panomap.errors import DataError
from panomap.instance.instances_json import read_completed, read_truth
from panomap.run import Run


def test_a_run_folder_with_a_link_out_is_refused(tmp_path):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    run = Run.create(tmp_path / "run")
    (run.root / "mesh").symlink_to(outside)
    with pytest.raises(DataError, match="mesh: is a link to .*elsewhere"):
        Run.open(run.root)
    assert not any(outside.iterdir())


@pytest.mark.parametrize("iid, mesh", [("../../../tmp/x", "7.ply"), (7, "../../etc/passwd"),
                                       (7, "/etc/passwd"), (-1, "7.ply"), (True, "7.ply")])
def test_completed_cars_json_cannot_name_a_path_outside_the_run(tmp_path, iid, mesh):
    car = {"instance_id": iid, "num_points": 10, "center_m": [0, 0, 0], "size_m": [4, 2, 1.5],
           "yaw_rad": 0.0, "mesh": mesh}
    path = tmp_path / "instances.json"
    path.write_text(json.dumps({"cars": [car]}))
    with pytest.raises(DataError, match="instances.json"):
        read_completed(path)


def test_ground_truth_json_cannot_point_outside_its_folder(tmp_path):
    gt = tmp_path / "gt"
    gt.mkdir()
    (gt / "cars").symlink_to(tmp_path)
    for mesh in ("../x.ply", "/etc/passwd", "cars/x.ply"):
        (gt / "instances.json").write_text(json.dumps([{"instance_id": 1, "mesh": mesh}]))
        with pytest.raises(DataError, match="points outside|not a relative path"):
            read_truth(gt / "instances.json")


def test_a_prior_with_the_wrong_shapes_or_dtype_is_refused_before_use(tmp_path):
    from panomap.instance.prior import PRIOR_KIND, CarPrior, PriorArch, SdfDecoder
    from panomap.io import tensorfile

    arch = PriorArch(latent_dim=8, hidden_dim=16, num_layers=2)
    good = CarPrior(SdfDecoder(arch), torch.zeros(3, 8), ["a", "b", "c"], {})
    good.save(tmp_path / "ok.safetensors")
    assert CarPrior.load(tmp_path / "ok.safetensors").latents.shape == (3, 8)
    blob = tensorfile.load(tmp_path / "ok.safetensors", PRIOR_KIND)
    bad = {"latents": torch.zeros(3, 9), "names": ["a"]}
    for key, value in bad.items():
        tensorfile.save(tmp_path / "bad.safetensors", {**blob, key: value}, PRIOR_KIND)
        with pytest.raises(DataError, match="bad.safetensors: is a damaged panomap car prior"):
            CarPrior.load(tmp_path / "bad.safetensors")
    first = next(iter(blob["decoder"]))
    for wrong in (blob["decoder"][first].double(), blob["decoder"][first][:1]):
        tensorfile.save(tmp_path / "bad.safetensors",
                        {**blob, "decoder": {**blob["decoder"], first: wrong}}, PRIOR_KIND)
        with pytest.raises(DataError, match="damaged panomap car prior"):
            CarPrior.load(tmp_path / "bad.safetensors")
    huge = {**blob, "arch": {**blob["arch"], "hidden_dim": 10**9}}
    tensorfile.save(tmp_path / "bad.safetensors", huge, PRIOR_KIND)
    with pytest.raises(DataError, match="damaged panomap car prior"):
        CarPrior.load(tmp_path / "bad.safetensors")  # checked on the meta device: no 4 GB
