"""Encodings, the model, the loss terms and the SceneMap query API."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from panomap.config import LossConfig, ModelConfig, load_config
from panomap.scene.checkpoint import save_scene_model
from panomap.scene.encoding import FourierEncoding, PositionalEncoding
from panomap.scene.losses import scene_loss
from panomap.scene.model import SceneModel, model_bytes
from panomap.scene.normalize import Normalizer
from panomap.scene.scene_map import SceneMap


def test_fourier_features_follow_the_paper():
    enc = FourierEncoding(num_frequencies=4096, sigma=8.0)
    assert abs(float(enc.B.std()) - 8.0) < 0.3
    p = torch.rand(5, 3)
    g = enc(p)
    assert g.shape == (5, 8192)
    assert torch.allclose(g[:, :4096] ** 2 + g[:, 4096:] ** 2, torch.ones(5, 4096), atol=1e-5)
    assert PositionalEncoding(10)(p).shape == (5, 63)
    assert not FourierEncoding(8, 1.0).B.requires_grad
    assert FourierEncoding(8, 1.0, learnable=True).B.requires_grad


@pytest.mark.parametrize("encoding", ["fourier", "positional", "learnable_fourier", "none"])
@pytest.mark.parametrize("activation", ["relu", "sine"])
def test_every_encoding_and_activation_runs(encoding, activation):
    cfg = ModelConfig(encoding=encoding, activation=activation, hidden_dim=16,
                      semantic_hidden_dim=16, num_frequencies=8)
    m = SceneModel(cfg, half_extent_m=50.0)
    p = torch.rand(7, 3) * 2 - 1
    assert m.sdf_m(p).shape == (7,) and m.semantic_logits(p).shape == (7, 20)


def test_paper_model_size():
    # Two 4x256 MLPs on 2x128 Fourier features: 531,733 fp32 numbers, 2.13 MB (the paper
    # quotes about 1.8 MB; 4 hidden layers of 256 cannot be much smaller than this).
    nbytes = model_bytes(SceneModel(load_config("paper").model, half_extent_m=100.0))
    assert 2.0e6 < nbytes < 2.3e6


def test_loss_terms_and_off_surface_reading():
    torch.manual_seed(0)
    m = SceneModel(ModelConfig(encoding="fourier", hidden_dim=32, semantic_hidden_dim=32,
                                num_frequencies=16), 10.0)
    s = torch.rand(64, 3) * 2 - 1
    n = torch.nn.functional.normalize(torch.randn(64, 3), dim=-1)
    lab = torch.randint(1, 20, (64,), dtype=torch.uint8)
    off = torch.rand(128, 3) * 2 - 1
    cfg = LossConfig(gradient="analytic", eikonal_points_per_iter=32, surface_weight=3.0,
                     normal_weight=1.0, off_surface_weight=0.1)
    total, terms = scene_loss(m, s, n, lab, off, cfg)
    total.backward()
    assert set(terms) == {"eik", "surf", "normal", "off", "sem"}
    assert all(np.isfinite(v) for v in terms.values())
    assert 0.0 <= terms["off"] <= 1.0 and 0.0 <= terms["normal"] <= 2.0
    # psi only pushes F away from zero: a large |F| gives no off-surface loss, whatever its sign.
    with torch.no_grad():
        m.sdf_net[-1].bias.fill_(5.0)
    assert scene_loss(m, s, n, lab, off, cfg)[1]["off"] < 1e-6
    # Unlabelled points (train id 0) are ignored by the semantic head.
    assert scene_loss(m, s, n, torch.zeros_like(lab), off, cfg)[1]["sem"] == 0.0


def test_scene_map_roundtrip(tmp_path):
    cfg = ModelConfig(encoding="fourier", hidden_dim=16, semantic_hidden_dim=16,
                      num_frequencies=8)
    norm = Normalizer(np.array([-10.0, -20.0, -5.0]), np.array([30.0, 20.0, 5.0]))
    m = SceneModel(cfg, norm.half_extent_m)
    xyz = np.random.default_rng(0).uniform(-5, 5, (100, 3)).astype(np.float32)
    save_scene_model(tmp_path, m, cfg.model_dump(mode="json"), norm.state_dict(), xyz,
                     np.full(100, 9, np.uint8))
    sm = SceneMap.load(tmp_path)
    q = np.random.default_rng(1).uniform(-9, 29, (1000, 3))
    sm.chunk_points = 300  # several chunks
    expect = m.sdf_m(torch.from_numpy(norm.to_unit(q))).detach().numpy()
    assert np.allclose(sm.sdf(q), expect, atol=1e-5)
    assert sm.semantic_probs(q).shape == (1000, 20)
    assert sm.semantics(q).dtype == np.uint8 and sm.sdf(np.zeros((0, 3))).shape == (0,)
    assert np.allclose(sm.bounds_min_m, [-10, -20, -5]) and sm.model_bytes == model_bytes(m)
    pts, ids = sm.map_points()
    assert pts.shape == (100, 3) and np.all(ids == 9)
    # Isotropic: one metre is the same number of units along every axis.
    steps = norm.to_unit(np.eye(3) + 1.0) - norm.to_unit(np.ones((3, 3)))
    assert np.allclose(np.linalg.norm(steps, axis=1), 1.0 / norm.half_extent_m)


def test_scene_map_load_errors_name_the_file(tmp_path):
    from panomap.errors import DataError
    from panomap.io import tensorfile
    from panomap.scene.checkpoint import SCENE_MODEL_NAME

    tensorfile.save(tmp_path / SCENE_MODEL_NAME, {"format": 1}, "something-else")
    with pytest.raises(DataError, match="scene_model.safetensors: is a 'something-else' file"):
        SceneMap.load(tmp_path)
    cfg = ModelConfig(encoding="fourier", hidden_dim=16, semantic_hidden_dim=16,
                      num_frequencies=8)
    norm = Normalizer(np.zeros(3), np.ones(3))
    blob = cfg.model_dump(mode="json")
    save_scene_model(tmp_path, SceneModel(cfg, 0.5), blob | {"hidden_dim": 32},
                     norm.state_dict(), np.zeros((1, 3), np.float32), np.zeros(1, np.uint8))
    with pytest.raises(DataError, match="scene_model.safetensors: its network does not match"):
        SceneMap.load(tmp_path)
