"""Completing a partially seen car with the prior: a MAP fit of its latent code (eq. 10).

The car's points go into its box frame and the unit cube, where they are SDF = 0 samples. Beyond
the paper, and optional (off by default: it did not measurably help, see BENCHMARKS.md), points
on the sensor rays in front of each hit are free space and must have SDF >= 0 (a hinge).
The fit starts from the training code that explains the points best, runs Adam on z with the
decoder frozen, and is done for both headings of the box; the heading with the lower loss wins
(the 180-degree ambiguity). The winner is meshed by marching cubes on the unit cube and mapped
back to the world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from panomap.instance.box import CarBox
from panomap.instance.prior import CarPrior, clamped_l1, latent_penalty
from panomap.mesh.unit_cube import mesh_unit_cube


@dataclass
class FitSettings:
    iterations: int = 200
    learning_rate: float = 5e-3
    max_points: int = 3000  # observed points used per car (random subset)
    free_space: bool = False
    free_per_point: int = 1
    free_range_m: tuple[float, float] = (0.1, 1.5)  # distances before the hit along the ray
    free_weight: float = 1.0
    grid_resolution: int = 64
    seed: int = 0


@dataclass
class FitResult:
    mesh: object  # trimesh.Trimesh in world coordinates
    latent: np.ndarray
    loss: float
    box: CarBox  # the box with the heading that won
    flipped: bool


def free_space_points(pts: np.ndarray, origins: np.ndarray, cfg: FitSettings,
                      rng: np.random.Generator) -> np.ndarray:
    """World points on each hit's sensor ray, ``free_range_m`` in front of the hit."""
    rays = pts - origins
    rng_m = np.linalg.norm(rays, axis=1, keepdims=True)
    dirs = rays / np.maximum(rng_m, 1e-9)
    k = cfg.free_per_point
    u = rng.uniform(*cfg.free_range_m, size=(len(pts), k))
    u = np.minimum(u, rng_m - 0.05)  # never behind the sensor
    return (pts[:, None, :] - u[..., None] * dirs[:, None, :]).reshape(-1, 3)


def _loss(prior: CarPrior, z: torch.Tensor, surf: torch.Tensor, free: torch.Tensor | None,
          cfg: FitSettings) -> torch.Tensor:
    """Per-code objective for (K, D) codes: mean |f| on the surface, hinge in free space, prior."""
    arch = prior.arch
    K = z.shape[0]
    pred = prior.decoder(z[:, None, :].expand(-1, len(surf), -1).reshape(-1, z.shape[1]),
                         surf.repeat(K, 1)).reshape(K, -1)
    loss = clamped_l1(pred, torch.zeros_like(pred), arch.clamp_delta).mean(dim=1)
    if free is not None and len(free):
        fpred = prior.decoder(z[:, None, :].expand(-1, len(free), -1).reshape(-1, z.shape[1]),
                              free.repeat(K, 1)).reshape(K, -1)
        loss = loss + cfg.free_weight * torch.relu(-fpred).mean(dim=1)
    return loss + latent_penalty(z, arch.latent_sigma)


def _best_training_code(prior: CarPrior, surf, free, cfg: FitSettings) -> torch.Tensor:
    """The training latent with the lowest loss on these points (a good start for Adam)."""
    with torch.no_grad():
        sub = surf[: min(len(surf), 256)]  # the points are already in random order
        fsub = None if free is None else free[: min(len(free), 256)]
        losses = torch.cat([_loss(prior, chunk, sub, fsub, cfg)
                            for chunk in prior.latents.split(32)])
    return prior.latents[int(torch.argmin(losses))].clone()


def fit_latent(prior: CarPrior, surf: np.ndarray, free: np.ndarray | None,
               cfg: FitSettings) -> tuple[np.ndarray, float]:
    """MAP latent for unit-cube surface points (and free-space points); returns (z, loss)."""
    surf_t = torch.as_tensor(surf, dtype=torch.float32)
    free_t = None if free is None else torch.as_tensor(free, dtype=torch.float32)
    # The decoder stays fixed: no gradients for its weights, and the caller's flags come back.
    params = list(prior.decoder.parameters())
    flags = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    try:
        z = torch.nn.Parameter(_best_training_code(prior, surf_t, free_t, cfg)[None])
        opt = torch.optim.Adam([z], lr=cfg.learning_rate)
        for _ in range(cfg.iterations):
            loss = _loss(prior, z, surf_t, free_t, cfg).sum()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        with torch.no_grad():
            final = float(_loss(prior, z, surf_t, free_t, cfg).sum())
    finally:
        for p, flag in zip(params, flags, strict=True):
            p.requires_grad_(flag)
    return z.detach()[0].numpy(), final


def latent_mesh(prior: CarPrior, z: np.ndarray, resolution: int = 64):
    """The prior's surface for code ``z`` in the unit cube (None if it has none)."""
    zt = torch.as_tensor(z, dtype=torch.float32)
    return mesh_unit_cube(lambda p: prior.decoder(zt.expand(len(p), -1), p), resolution)


def fit_car(prior: CarPrior, box: CarBox, pts: np.ndarray, origins: np.ndarray | None,
            cfg: FitSettings) -> FitResult | None:
    """Complete one car from its world points (and their sensor origins); None if no surface."""
    rng = np.random.default_rng(cfg.seed)
    keep = rng.choice(len(pts), size=min(len(pts), cfg.max_points), replace=False)
    pts = np.asarray(pts, dtype=np.float64)[keep]
    free_world = None
    if cfg.free_space and origins is not None:
        free_world = free_space_points(pts, np.asarray(origins, dtype=np.float64)[keep], cfg, rng)
    best = None
    for flipped, b in ((False, box), (True, box.flipped())):
        free = None
        if free_world is not None:
            free = b.to_unit(free_world)
            free = free[np.all(np.abs(free) < 0.5, axis=1)]
        z, loss = fit_latent(prior, b.to_unit(pts), free, cfg)
        if best is None or loss < best[1]:
            best = (z, loss, b, flipped)
    z, loss, b, flipped = best
    mesh = latent_mesh(prior, z, cfg.grid_resolution)
    if mesh is None:
        return None
    mesh.vertices = b.from_unit(mesh.vertices)
    return FitResult(mesh, z, loss, b, flipped)
