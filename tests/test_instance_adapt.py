"""Test-time adaptation of a (tiny) prior's decoder to one car's points."""

from __future__ import annotations

import numpy as np
import torch

from panomap.config import InstanceConfig
from panomap.instance.adapt import adapt_decoder
from panomap.instance.prior import CarPrior, PriorArch, SdfDecoder


def _tiny_prior() -> CarPrior:
    torch.manual_seed(0)
    arch = PriorArch(latent_dim=4, hidden_dim=32, num_layers=4)
    return CarPrior(SdfDecoder(arch).eval(), torch.zeros(2, 4), ["a", "b"], {})


def test_adaptation_fits_the_points_keeps_free_space_and_leaves_the_prior() -> None:
    torch.set_num_threads(1)
    prior = _tiny_prior()
    before = [p.detach().clone() for p in prior.decoder.parameters()]
    rng = np.random.default_rng(0)
    # One side of a car-like slab at y = -0.15, seen from y = -1.
    surf = np.stack([rng.uniform(-0.4, 0.4, 400), np.full(400, -0.15),
                     rng.uniform(-0.2, 0.2, 400)], axis=1)
    origins = np.tile([0.0, -1.0, 0.0], (400, 1))
    z = np.zeros(4)
    cfg = InstanceConfig(adapt_steps=150, adapt_learning_rate=3e-3, adapt_surface_points=400,
                         adapt_free_points=400, adapt_anchor_points=200, adapt_anchor_weight=1.0)
    decoder = adapt_decoder(prior, z, surf, origins, cfg)

    def f(dec, pts) -> np.ndarray:
        with torch.no_grad():
            return dec(torch.zeros(len(pts), 4), torch.as_tensor(pts, dtype=torch.float32)).numpy()

    mirror = surf * [1.0, -1.0, 1.0]
    assert np.abs(f(decoder, surf)).mean() < 0.5 * np.abs(f(prior.decoder, surf)).mean()
    assert np.abs(f(decoder, mirror)).mean() < 0.5 * np.abs(f(prior.decoder, mirror)).mean()
    free = surf + [0.0, -0.1, 0.0]  # on the rays, in front of the hits: SDF >= 0 there
    violation = [np.maximum(-f(d, free), 0.0).mean() for d in (prior.decoder, decoder)]
    assert violation[1] < 0.2 * violation[0]
    for p, q in zip(prior.decoder.parameters(), before, strict=True):
        assert torch.equal(p, q)  # only the copy was tuned
