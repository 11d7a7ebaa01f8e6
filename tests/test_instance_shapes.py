"""ShapeNetCore car folders: found, rotated into the car frame, and trained on by the CLI."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from panomap.cli import main
from panomap.errors import DataError
from panomap.instance.prior import CarPrior
from panomap.instance.shapes import (
    SHAPENET_CAR_SYNSET,
    SHAPENET_TO_CANONICAL,
    load_shapenet_mesh,
    shapenet_model_paths,
)


def _fake_shapenet(root, count: int = 2):
    """ShapeNet-style OBJ cars: y-up, long along z (front at -z), one face missing."""
    for i in range(count):
        box = trimesh.creation.box(extents=(0.4, 0.3 + 0.05 * i, 0.9))
        holed = trimesh.Trimesh(box.vertices, box.faces[1:], process=False)
        path = root / SHAPENET_CAR_SYNSET / f"model{i}" / "models" / "model_normalized.obj"
        path.parent.mkdir(parents=True)
        holed.export(path)
    return root


def test_shapenet_folder_is_read_in_the_car_frame(tmp_path) -> None:
    root = _fake_shapenet(tmp_path / "ShapeNetCore")
    paths = shapenet_model_paths(root)
    assert [p.parent.parent.name for p in paths] == ["model0", "model1"]
    mesh = load_shapenet_mesh(paths[0])
    assert np.allclose(mesh.extents, [0.9, 0.4, 0.3])  # long axis now forward (+x), up +z
    assert np.linalg.det(SHAPENET_TO_CANONICAL) == pytest.approx(1.0)
    with pytest.raises(DataError, match="model_normalized.obj"):
        shapenet_model_paths(tmp_path)


def test_prior_train_command_on_a_shapenet_folder(tmp_path) -> None:
    root = _fake_shapenet(tmp_path / "sn")
    out = tmp_path / "prior.safetensors"
    sets = ["prior.shapes=2", "prior.samples_per_shape=1000", "prior.epochs=3",
            "prior.latent_dim=8", "prior.hidden_dim=16", "prior.num_layers=2",
            "prior.points_per_shape=128"]
    args = ["prior", "train", "--cars", str(root), "--out", str(out),
            "--cache", str(tmp_path / "cache"), *(a for s in sets for a in ("--set", s))]
    try:
        main(args)
    except SystemExit as err:
        assert err.code in (0, None)
    prior = CarPrior.load(out)
    assert prior.names == ["model0", "model1"]
    assert prior.info["epochs_done"] == 3 and len(prior.info["loss_history"]) == 3
