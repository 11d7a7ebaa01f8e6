"""Test-time adaptation of the prior's decoder to one car's observations (DIST / DeepSDF with a
fine-tuned decoder).

A fitted latent only reaches shapes the prior can express: a car of a type it never saw (a
pickup's open bed, a truck's cargo box) comes out as the nearest trained shape. Where the car
was observed, the observations are the truth, so after the latent fit a copy of the decoder is
fine-tuned on this car alone, with three terms in the corrected canonical cube:

- surface: |f| at the observed points and their left-right mirror images (cars are symmetric,
  so a one-side view constrains the hidden side too);
- free space: f >= 0 (a hinge) at points on the sensor rays in front of each hit, and at their
  mirror images: what the sensor saw through cannot be inside the car (this carves a bed or a
  gap that the prior filled);
- anchor: |f - f_prior| at points farther than ``anchor_clear`` from every observed or mirrored
  point, near the prior's surface: where nothing was seen, the prior's shape stays.

Only the decoder's weights change, for this car; the shipped prior is untouched.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from panomap.config import InstanceConfig
from panomap.instance.prior import CarPrior, SdfDecoder, clamped_l1

MIRROR = np.array([1.0, -1.0, 1.0])


def free_samples(surf: np.ndarray, origins: np.ndarray, cfg: InstanceConfig,
                 rng: np.random.Generator) -> np.ndarray:
    """Points on each hit's ray in front of it (canonical units), kept inside the cube."""
    rays = surf - origins
    dist = np.linalg.norm(rays, axis=1, keepdims=True)
    dirs = rays / np.maximum(dist, 1e-9)
    u = rng.uniform(*cfg.adapt_free_range, size=(len(surf), 1))
    u = np.minimum(u, dist - 1e-3)
    pts = surf - u * dirs
    return pts[np.all(np.abs(pts) < 0.5, axis=1)]


def anchor_samples(prior: CarPrior, z: np.ndarray, observed: np.ndarray, count: int,
                   clear: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points near the prior's surface for ``z`` (|f| < 0.05) and some uniform ones, all farther
    than ``clear`` from every observed point, with the prior's values there."""
    from scipy.spatial import cKDTree

    cand = rng.uniform(-0.5, 0.5, size=(40 * count, 3)).astype(np.float32)
    dev = prior.latents.device
    with torch.no_grad():
        zt = torch.as_tensor(z, dtype=torch.float32, device=dev)[None].expand(len(cand), -1)
        f = prior.decoder(zt, torch.from_numpy(cand).to(dev)).cpu().numpy()
    far = cKDTree(observed).query(cand, k=1)[0] > clear
    near = np.flatnonzero(far & (np.abs(f) < 0.05))
    rest = np.flatnonzero(far & (np.abs(f) >= 0.05))
    n_near = min(len(near), (3 * count) // 4)
    pick = np.concatenate([rng.choice(near, n_near, replace=False),
                           rng.choice(rest, min(len(rest), count - n_near), replace=False)])
    return cand[pick], f[pick]


def adapt_decoder(prior: CarPrior, z: np.ndarray, surf: np.ndarray, origins: np.ndarray | None,
                  cfg: InstanceConfig) -> SdfDecoder:
    """A copy of the decoder fine-tuned on one car: ``surf`` are its points and ``origins`` their
    sensor positions (None: no free-space term), both in the corrected canonical cube."""
    rng = np.random.default_rng(cfg.seed)
    dev = prior.latents.device
    surf = np.asarray(surf, dtype=np.float64)
    both = np.concatenate([surf, surf * MIRROR])
    free = None
    if origins is not None and cfg.adapt_free_weight > 0:
        f1 = free_samples(surf, np.asarray(origins, dtype=np.float64), cfg, rng)
        free = torch.as_tensor(np.concatenate([f1, f1 * MIRROR]), dtype=torch.float32,
                               device=dev)
    anchor, target = anchor_samples(prior, z, both, cfg.adapt_anchor_points * 4,
                                    cfg.adapt_anchor_clear, rng)
    anchor_t, target_t = torch.from_numpy(anchor).to(dev), torch.from_numpy(target).to(dev)
    surf_t = torch.as_tensor(both, dtype=torch.float32, device=dev)
    decoder = copy.deepcopy(prior.decoder).train()
    for p in decoder.parameters():
        p.requires_grad_(True)
    zt = torch.as_tensor(z, dtype=torch.float32, device=dev)[None]
    delta = prior.arch.clamp_delta
    gen = torch.Generator().manual_seed(cfg.seed)
    opt = torch.optim.Adam(decoder.parameters(), lr=cfg.adapt_learning_rate)

    def pick(t: torch.Tensor, n: int) -> torch.Tensor:
        return t if len(t) <= n else t[torch.randint(len(t), (n,), generator=gen).to(dev)]

    for _ in range(cfg.adapt_steps):
        s = pick(surf_t, 2 * cfg.adapt_surface_points)
        loss = clamped_l1(decoder(zt.expand(len(s), -1), s), torch.zeros(len(s), device=dev),
                          delta).mean()
        if free is not None and len(free):
            fr = pick(free, cfg.adapt_free_points)
            hinge = torch.relu(-decoder(zt.expand(len(fr), -1), fr)).mean()
            loss = loss + cfg.adapt_free_weight * hinge
        if len(anchor_t) and cfg.adapt_anchor_weight > 0:
            ids = torch.randint(len(anchor_t), (min(len(anchor_t), cfg.adapt_anchor_points),),
                                generator=gen).to(dev)
            pred = decoder(zt.expand(len(ids), -1), anchor_t[ids])
            loss = loss + cfg.adapt_anchor_weight * clamped_l1(pred, target_t[ids], delta).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    for p in decoder.parameters():
        p.requires_grad_(False)
    return decoder.eval()
