"""The compiled hash-grid kernels against the pure-torch reference: values and table gradients
to 1e-5 relative on dense and hashed levels, at cell borders and on the cube's faces, with one
thread and two; the fused inference query and the one-pass loss against their plain forms."""

from __future__ import annotations

import pytest
import torch

from panomap.config import Config
from panomap.device import compute_threads, pick_threads, use_threads
from panomap.errors import ConfigError
from panomap.scene.hash_grid import HashGridEncoding
from panomap.scene.losses import fd_gradient, ray_bce, scene_loss
from panomap.scene.model import SceneModel


def _grid(features: int = 2) -> HashGridEncoding:
    # Table values near 1 (not the trained 1e-4 start) so a relative tolerance means something;
    # 2^12 rows: levels 0-1 dense, 2-5 hashed.
    enc = HashGridEncoding(10.0, 6, 4.0, 0.2, 12, features, seed=3, init_scale=1.0)
    assert enc.dense.tolist()[:2] == [True, True] and not any(enc.dense.tolist()[2:])
    return enc


def _points(enc: HashGridEncoding, n: int = 3000) -> torch.Tensor:
    """Random points, points exactly on cell borders of every level, the cube's faces and
    corners, and points outside the cube (clamped)."""
    g = torch.Generator().manual_seed(0)
    rand = torch.rand(n, 3, generator=g) * 2 - 1
    borders = []
    for r in enc.resolution.tolist():
        k = torch.randint(0, r + 1, (200, 3), generator=g).float()
        borders.append(k / (0.5 * r) - 1.0)  # nodes of that level: a weight of exactly 0 or 1
    faces = rand[:300].clone()
    faces[:100, 0], faces[100:200, 1], faces[200:, 2] = 1.0, -1.0, 1.0
    corners = torch.tensor([[a, b, c] for a in (-1.0, 1.0) for b in (-1.0, 1.0)
                            for c in (-1.0, 1.0)])
    outside = rand[:100] * 1.7
    return torch.cat([rand, *borders, faces, corners, outside]).contiguous()


@pytest.fixture(params=[1, 2], ids=["1 thread", "2 threads"])
def threads(request):
    before = compute_threads()
    yield use_threads(request.param)
    use_threads(before)


@pytest.mark.parametrize("features", [2, 3])
def test_kernel_values_match_the_reference(threads, features):
    enc = _grid(features)
    p = _points(enc)
    with torch.no_grad():
        got, want = enc(p), enc.reference(p)
    assert got.shape == want.shape == (len(p), 6 * features)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("features", [2, 3])
def test_kernel_table_gradient_matches_the_reference(threads, features):
    enc = _grid(features)
    p = _points(enc)
    w = torch.randn(len(p), 6 * features, generator=torch.Generator().manual_seed(1))
    grads = []
    for forward in (enc, enc.reference):
        enc.table.grad = None
        (forward(p) * w).sum().backward()
        grads.append(enc.table.grad.clone())
    assert grads[1].abs().sum() > 0 and (grads[1] != 0).sum() > 1000  # many rows touched
    torch.testing.assert_close(grads[0], grads[1], rtol=1e-5, atol=1e-5)


def test_the_result_does_not_depend_on_the_thread_count():
    enc = _grid()
    p = _points(enc, 20_000)
    w = torch.randn(len(p), 12, generator=torch.Generator().manual_seed(2))
    out = []
    before = compute_threads()
    for n in (1, 2):
        use_threads(n)
        enc.table.grad = None
        f = enc(p)
        (f * w).sum().backward()
        out.append((f.detach().clone(), enc.table.grad.clone()))
    use_threads(before)
    assert torch.equal(out[0][0], out[1][0]) and torch.equal(out[0][1], out[1][1])


def test_a_point_gradient_falls_back_to_the_differentiable_reference():
    enc = _grid()
    p = _points(enc, 200).requires_grad_(True)
    (g,) = torch.autograd.grad(enc(p).sum(), p)
    assert g.shape == p.shape and g.abs().sum() > 0


def _trained_like_model() -> SceneModel:
    cfg = Config()
    model = SceneModel(cfg.model, 50.0, seed=0)
    with torch.no_grad():  # features of a trained map's size, so the MLP output varies
        model.encoding.table.normal_(0.0, 0.05)
    return model


def test_the_fused_query_equals_the_modules_forward():
    model = _trained_like_model().eval()
    p = torch.rand(40_000, 3, generator=torch.Generator().manual_seed(4)) * 0.4 - 0.2
    f, z = model.query(p, sdf=True, semantics=True, chunk=7_000)
    with torch.no_grad():
        f_ref, z_ref = model.sdf_and_logits(p)
    torch.testing.assert_close(f, f_ref, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(z, z_ref, rtol=1e-5, atol=1e-5)
    assert model.query(p[:0], sdf=True, semantics=False)[0].shape == (0,)


def test_the_one_pass_loss_equals_the_terms_computed_apart():
    cfg = Config()
    model = _trained_like_model()
    g = torch.Generator().manual_seed(5)
    surf = torch.rand(600, 3, generator=g) * 0.2 - 0.1
    normal = torch.nn.functional.normalize(torch.randn(600, 3, generator=g), dim=-1)
    label = torch.randint(0, 20, (600,), generator=g)
    off = torch.rand(300, 3, generator=g) * 2 - 1
    ray = torch.rand(900, 3, generator=g) * 0.2 - 0.1
    target = torch.randn(900, generator=g) * 0.2
    torch.manual_seed(0)
    _, terms = scene_loss(model, surf, normal, label, off, cfg.loss, ray, target)
    # The same terms, each with its own forward pass (the eikonal subset drawn the same way).
    torch.manual_seed(0)
    perm = torch.randperm(len(off))
    eik = off[perm[:cfg.loss.eikonal_points_per_iter]]
    with torch.no_grad():
        grad = fd_gradient(model, eik, cfg.loss.finite_difference_step_m)
        f_surf, logits = model.sdf_and_logits(surf)
        want = {"eik": float((grad.norm(dim=-1) - 1.0).abs().mean()),
                "surf": float(f_surf.abs().mean()),
                "ray": float(ray_bce(model.sdf_m(ray), target, cfg.loss.ray_sigmoid_scale_m)),
                "sem": float(torch.nn.functional.cross_entropy(logits[label > 0],
                                                               label[label > 0]))}
    for k, v in want.items():
        assert terms[k] == pytest.approx(v, rel=1e-5, abs=1e-7), k


def test_auto_threads_take_the_free_cores_and_a_bad_setting_is_one_sentence(monkeypatch):
    import os

    monkeypatch.setattr("panomap.device.cpu_count", lambda: 2)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.2, 0.2, 0.2))
    assert pick_threads("auto") == 2 and pick_threads(None) == 2
    monkeypatch.setattr(os, "getloadavg", lambda: (4.0, 4.0, 4.0))
    assert pick_threads("auto") == 1
    assert pick_threads(3) == 3
    with pytest.raises(ConfigError, match="positive number or 'auto'"):
        pick_threads(0)
