"""The local-feature encodings, the finite-difference gradient and the ray samples."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from panomap.config import Config, LossConfig, ModelConfig
from panomap.scene.hash_grid import HashGridEncoding
from panomap.scene.losses import fd_gradient, ray_bce, scene_loss
from panomap.scene.model import SceneModel, model_bytes
from panomap.scene.normalize import Normalizer
from panomap.scene.sampling import Sampler
from panomap.scene.sparse_grid import SparseGridEncoding

HALF = 4.0  # metres per unit of the cube


def _field(xyz: torch.Tensor) -> torch.Tensor:
    """An analytic field that is linear in each coordinate separately (trilinear exact)."""
    x, y, z = xyz.unbind(-1)
    return 0.3 + 0.5 * x - 0.2 * y + 0.7 * z + 0.4 * x * y - 0.6 * y * z + 0.25 * x * y * z


def _node_unit(ijk: torch.Tensor, res: int) -> torch.Tensor:
    return ijk.to(torch.float32) / res * 2.0 - 1.0


def _set_from_field(enc, level: int, res: int, nodes: torch.Tensor, rows: torch.Tensor) -> None:
    with torch.no_grad():
        enc.table[rows, 0] = _field(_node_unit(nodes, res))


def test_dense_hash_level_is_exact_at_nodes_and_trilinear_between() -> None:
    # One level of 1 m cells over an 8 m cube: 9^3 nodes fit the 2^10 table, so it is dense.
    enc = HashGridEncoding(HALF, 1, 1.0, 1.0, 10, 1)
    res = int(enc.resolution[0])
    assert bool(enc.dense[0]) and res == 8
    nodes = torch.stack(torch.meshgrid(*[torch.arange(res + 1)] * 3, indexing="ij"), -1)
    nodes = nodes.reshape(-1, 3)
    rows = enc.corner_index(nodes, 0)
    _set_from_field(enc, 0, res, nodes, rows)
    at_nodes = enc(_node_unit(nodes, res)).squeeze(-1)
    assert torch.allclose(at_nodes, _field(_node_unit(nodes, res)), atol=1e-6)
    # Between nodes the blend of a multilinear field is the field itself.
    p = torch.rand(500, 3, generator=torch.Generator().manual_seed(0)) * 1.98 - 0.99
    assert torch.allclose(enc(p).squeeze(-1), _field(p), atol=1e-5)


def test_hashed_level_is_exact_where_no_two_corners_collide() -> None:
    enc = HashGridEncoding(HALF, 1, 0.05, 0.05, 16, 1)  # 160^3 nodes > 2^16 rows: hashed
    assert not bool(enc.dense[0])
    res = int(enc.resolution[0])
    cell = torch.tensor([[37, 81, 12]])
    nodes = cell + torch.tensor([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
    rows = enc.corner_index(nodes, 0)
    assert len(set(rows.tolist())) == 8  # this cell's corners do not collide
    _set_from_field(enc, 0, res, nodes, rows)
    w = torch.rand(200, 3, generator=torch.Generator().manual_seed(1))
    p = _node_unit(cell.float() + w, res)
    assert torch.allclose(enc(p).squeeze(-1), _field(p), atol=1e-5)


def test_sparse_grid_allocates_near_points_only_and_interpolates_exactly() -> None:
    enc = SparseGridEncoding(HALF, 1, 0.5, 0.5, 12, 1, band_m=0.1)
    res = int(enc.resolution[0])
    pts = torch.tensor([[0.1875, -0.1875, 0.0625], [0.5625, 0.4375, -0.3125]])  # cell centres
    added = enc.allocate(pts)
    assert added == 16  # two cells, no shared corner, band smaller than a cell
    assert int(enc.num_rows) == 16
    keys, rows = enc.keys_0, enc.rows_0
    ijk = torch.stack([keys >> 42, (keys >> 21) & ((1 << 21) - 1), keys & ((1 << 21) - 1)], -1)
    _set_from_field(enc, 0, res, ijk, rows)
    lo = torch.floor((pts + 1) * 0.5 * res)
    w = torch.rand(100, 3, generator=torch.Generator().manual_seed(2))
    for cell in lo:
        p = _node_unit(cell + w, res)
        assert torch.allclose(enc(p).squeeze(-1), _field(p), atol=1e-5)
    far = torch.tensor([[-0.9, 0.9, 0.9]])  # nobody allocated there: the zero row
    assert float(enc(far).detach().abs().max()) == 0.0
    assert enc.allocate(pts) == 0  # allocating again adds nothing


def test_sparse_grid_saves_only_used_rows_and_round_trips() -> None:
    cfg = ModelConfig(encoding="sparse_grid", grid_levels=3, grid_coarsest_cell_m=2.0,
                      grid_finest_cell_m=0.5, grid_log2_table_size=12, hidden_dim=16,
                      num_hidden_layers=1, semantic_hidden_dim=16, semantic_num_hidden_layers=1)
    m = SceneModel(cfg, HALF)
    m.encoding.allocate(torch.rand(50, 3) * 0.4)
    used = int(m.encoding.num_rows)
    state = m.state_dict()
    assert state["encoding.table"].shape[0] == used < m.encoding.capacity
    m2 = SceneModel(cfg, HALF)
    m2.load_state_dict(state)
    p = torch.rand(64, 3) * 0.4
    assert torch.equal(m.sdf_m(p), m2.sdf_m(p))


@pytest.mark.parametrize("encoding", ["hash_grid", "fourier"])
def test_finite_difference_gradient_matches_autograd(encoding: str) -> None:
    torch.manual_seed(0)
    cfg = ModelConfig(encoding=encoding, grid_levels=4, grid_coarsest_cell_m=2.0,
                      grid_finest_cell_m=0.5, grid_log2_table_size=12, hidden_dim=32,
                      num_hidden_layers=2, num_frequencies=16, fourier_sigma=1.0)
    m = SceneModel(cfg, HALF).double()
    if encoding == "hash_grid":
        with torch.no_grad():
            m.encoding.table.normal_(0, 0.3)
    p = (torch.rand(64, 3, dtype=torch.float64) * 1.6 - 0.8).requires_grad_(True)
    (g,) = torch.autograd.grad(m.sdf_m(p).sum(), p)
    g = g / HALF
    fd = fd_gradient(m, p.detach(), 1e-4)
    # Trilinear features have kinks at cell faces: compare where the FD step stays in a cell.
    close = (fd - g).norm(dim=-1) <= 1e-3 * (1 + g.norm(dim=-1))
    assert close.float().mean() > 0.9


def test_ray_samples_have_the_right_sign_on_both_sides_of_the_hit() -> None:
    cfg = Config().sampling.model_copy(update={
        "ray_near_samples": 4, "ray_free_samples": 2, "ray_behind_samples": 3,
        "ray_normal_correction": False})
    norm = Normalizer(np.full(3, -50.0), np.full(3, 50.0))
    sampler = Sampler(cfg, norm)
    rng = np.random.default_rng(0)
    origin = np.zeros((200, 3))
    hit = rng.uniform(-20, 20, (200, 3))
    normal = -hit / np.linalg.norm(hit, axis=1, keepdims=True)
    xyz, target = sampler.ray_samples(hit, origin, normal, rng)
    near_n = 200 * 4
    # Distance from the sensor along the ray versus the hit's: nearer = free = positive.
    rep = np.repeat(np.linalg.norm(hit, axis=1), 4)
    near_r = np.linalg.norm(xyz[:near_n], axis=1)
    assert np.all(np.sign(target[:near_n]) == np.sign(rep - near_r))
    assert np.allclose(target[:near_n], rep - near_r, atol=1e-4)
    behind = slice(near_n, near_n + 200 * 3)  # behind the hit: inside, negative
    assert np.all(target[behind] < 0)
    assert np.all(np.linalg.norm(xyz[behind], axis=1) > np.repeat(np.linalg.norm(hit, axis=1), 3))
    assert np.all(target[near_n + 200 * 3:] > 0)  # free space between sensor and hit
    # With the normal correction a near target is the distance to the hit's tangent plane.
    tilted = np.tile([[0.0, 0.0, 1.0]], (200, 1))
    corrected = Sampler(cfg.model_copy(update={"ray_normal_correction": True}), norm)
    xyz2, t2 = corrected.ray_samples(hit, origin, tilted, np.random.default_rng(0))
    plane = (xyz2[:near_n] - np.repeat(hit, 4, axis=0)) @ np.array([0.0, 0.0, 1.0])
    assert np.allclose(np.abs(t2[:near_n]), np.abs(plane), atol=1e-4)


def test_ray_bce_is_smallest_at_the_target() -> None:
    t = torch.tensor([0.2, -0.1, 0.0])
    best = ray_bce(t, t, 0.08)
    for shift in (-0.05, 0.05):
        assert ray_bce(t + shift, t, 0.08) > best


def test_fd_loss_trains_the_semantic_head_and_counts_saved_bytes() -> None:
    cfg = ModelConfig(encoding="hash_grid", grid_levels=3, grid_log2_table_size=10,
                      hidden_dim=16, num_hidden_layers=1, semantic_hidden_dim=16,
                      semantic_num_hidden_layers=1, save_dtype="float16")
    m = SceneModel(cfg, HALF)
    s = torch.rand(32, 3) * 0.5
    n = torch.nn.functional.normalize(torch.randn(32, 3), dim=-1)
    lab = torch.randint(1, 20, (32,))
    loss_cfg = LossConfig(gradient="finite_difference", eikonal_points_per_iter=16, ray_weight=1.0)
    total, terms = scene_loss(m, s, n, lab, torch.rand(64, 3), loss_cfg, torch.rand(40, 3),
                              torch.randn(40))
    total.backward()
    assert terms["sem"] > 0 and terms["ray"] > 0 and terms["eik"] > 0
    assert m.semantic_net[0].weight.grad is not None
    saved = m.export_state_dict("float16")
    assert saved["encoding.table"].dtype == torch.float16
    assert model_bytes(m) == sum(t.numel() * t.element_size() for t in saved.values())
