"""Completing a partially seen car with the prior: a MAP fit of its latent code (eq. 10).

The car's points go into its box frame and the unit cube, where they are SDF = 0 samples. Beyond
the paper, and optional (off by default: it did not measurably help), points
on the sensor rays in front of each hit are free space and must have SDF >= 0 (a hinge).
The fit starts from the training code that explains the points best, runs Adam on z with the
decoder frozen, and is done for both headings of the box (the 180-degree ambiguity). The heading
whose surface lies nearest the points, in metres (the residual below), wins: the fit's loss is in
the corrected cube's units, with the mirrored points and the penalties in it, and it can prefer
the wrong end of a car it fits tightly (``benchmarks/prior_generalisation.py eval --select-by``
compares the two; BENCHMARKS.md "Instances"). A box cut off at the sensor's top beam is also
tried taller. There the loss chooses the height: the extra height is where nothing was seen,
so the residuals barely differ and the prior's term in the loss has to decide. Points just below
the ground are free space (:mod:`panomap.instance.ground`). Each candidate is meshed by
marching cubes on the unit cube and mapped back to the world.

Detected boxes are wrong by a few degrees, decimetres and per cent, so the fit also refines a
small pose correction of the box (yaw, a shift and an isotropic scale, :class:`PoseCorrection`)
jointly with z, each held near zero by a Gaussian penalty of the size of a detector's errors.
Cars are mirror-symmetric about their centre plane, so each point's mirror image in the corrected
canonical frame is a surface sample too: a car seen from one side gets its hidden side from its
own points, not from the prior alone. How well the result explains the points is its residual:
the mean distance of the car's points to the completed surface, in metres (the pipeline keeps
the scene's own geometry above a stated threshold instead of pasting a car that does not fit).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from panomap.config import InstanceConfig
from panomap.instance.adapt import adapt_decoder
from panomap.instance.box import CarBox
from panomap.instance.ground import ground_points, height_candidates
from panomap.instance.pose import PoseCorrection, canonical, pose_penalty
from panomap.instance.prior import CarPrior, clamped_l1, latent_penalty
from panomap.instance.union import union_mesh
from panomap.mesh.unit_cube import mesh_unit_cube


@dataclass
class FitResult:
    mesh: object  # trimesh.Trimesh in world coordinates
    latent: np.ndarray
    loss: float
    box: CarBox  # the box with the heading that won, pose correction applied
    flipped: bool
    residual_m: float = float("nan")  # mean distance of the observed points to ``mesh``


def free_space_points(pts: np.ndarray, origins: np.ndarray, cfg: InstanceConfig,
                      rng: np.random.Generator) -> np.ndarray:
    """World points on each hit's sensor ray, ``free_range_m`` in front of the hit."""
    rays = pts - origins
    rng_m = np.linalg.norm(rays, axis=1, keepdims=True)
    dirs = rays / np.maximum(rng_m, 1e-9)
    k = cfg.free_space_per_point
    u = rng.uniform(*cfg.free_space_range_m, size=(len(pts), k))
    u = np.minimum(u, rng_m - 0.05)  # never behind the sensor
    return (pts[:, None, :] - u[..., None] * dirs[:, None, :]).reshape(-1, 3)


def _loss(prior: CarPrior, z: torch.Tensor, surf: torch.Tensor, free: torch.Tensor | None,
          cfg: InstanceConfig) -> torch.Tensor:
    """Per-code objective for (K, D) codes: mean |f| on the surface, hinge in free space, prior."""
    arch = prior.arch
    K = z.shape[0]
    pred = prior.decoder(z[:, None, :].expand(-1, len(surf), -1).reshape(-1, z.shape[1]),
                         surf.repeat(K, 1)).reshape(K, -1)
    loss = clamped_l1(pred, torch.zeros_like(pred), arch.clamp_delta).mean(dim=1)
    if free is not None and len(free):
        fpred = prior.decoder(z[:, None, :].expand(-1, len(free), -1).reshape(-1, z.shape[1]),
                              free.repeat(K, 1)).reshape(K, -1)
        loss = loss + cfg.free_space_weight * torch.relu(-fpred).mean(dim=1)
    return loss + latent_penalty(z, arch.latent_sigma)


def _best_training_code(prior: CarPrior, surf, free, cfg: InstanceConfig) -> torch.Tensor:
    """The training latent with the lowest loss on these points (a good start for Adam)."""
    with torch.no_grad():
        sub = surf[: min(len(surf), 256)]  # the points are already in random order
        fsub = None if free is None else free[: min(len(free), 256)]
        losses = torch.cat([_loss(prior, chunk, sub, fsub, cfg)
                            for chunk in prior.latents.split(32)])
    return prior.latents[int(torch.argmin(losses))].clone()


def fit_latent(prior: CarPrior, surf: np.ndarray, free: np.ndarray | None,
               cfg: InstanceConfig, unit_scale: float = 0.2
               ) -> tuple[np.ndarray, float, PoseCorrection]:
    """MAP latent (and pose correction, if ``cfg.fit_pose``) for unit-cube surface points and
    free-space points; returns (z, loss, correction). ``unit_scale`` (unit-cube units per metre)
    converts the shift penalty's metres. Runs on the prior's device."""
    dev = prior.latents.device
    surf_t = torch.as_tensor(surf, dtype=torch.float32, device=dev)
    free_t = None if free is None else torch.as_tensor(free, dtype=torch.float32, device=dev)
    # The decoder stays fixed: no gradients for its weights, and the caller's flags come back.
    params = list(prior.decoder.parameters())
    flags = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    pose = torch.nn.Parameter(torch.zeros(5, device=dev), requires_grad=cfg.fit_pose)
    mirror = torch.tensor([1.0, -1.0, 1.0], device=dev)

    def objective(z: torch.Tensor) -> torch.Tensor:
        s_pts = canonical(surf_t, pose) if cfg.fit_pose else surf_t
        if cfg.fit_mirror:  # mirrored in the corrected frame, so the pose finds the symmetry plane
            s_pts = torch.cat([s_pts, s_pts * mirror])
        f_pts = free_t
        if free_t is not None and cfg.fit_pose:
            f_pts = canonical(free_t, pose)
        loss = _loss(prior, z, s_pts, f_pts, cfg).sum()
        if cfg.fit_pose:
            sigmas = (cfg.fit_yaw_sigma_rad, cfg.fit_shift_sigma_m, cfg.fit_scale_sigma)
            loss = loss + pose_penalty(pose, unit_scale, cfg.fit_pose_weight, sigmas)
        return loss

    try:
        z = torch.nn.Parameter(_best_training_code(prior, surf_t, free_t, cfg)[None])
        groups = [{"params": [z], "lr": cfg.fit_learning_rate}]
        if cfg.fit_pose:
            groups.append({"params": [pose], "lr": cfg.fit_pose_learning_rate})
        opt = torch.optim.Adam(groups)
        for _ in range(cfg.fit_iterations):
            loss = objective(z)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        with torch.no_grad():
            final = float(objective(z))
    finally:
        for p, flag in zip(params, flags, strict=True):
            p.requires_grad_(flag)
    correction = PoseCorrection.from_vector(pose.detach().cpu().numpy())
    return z.detach()[0].cpu().numpy(), final, correction


def surface_residual_m(mesh, pts: np.ndarray) -> float:
    """Mean distance (metres) of world points to a world mesh: how well it explains them."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    d = scene.compute_distance(o3d.core.Tensor(np.asarray(pts, np.float32))).numpy()
    return float(np.mean(d))


def latent_mesh(prior: CarPrior, z: np.ndarray, resolution: int = 64, decoder=None):
    """The prior's surface for code ``z`` in the unit cube (None if it has none); the decoder
    (the prior's, or ``decoder``, an adapted copy) runs on the prior's device."""
    dev = prior.latents.device
    zt = torch.as_tensor(z, dtype=torch.float32, device=dev)
    dec = prior.decoder if decoder is None else decoder
    return mesh_unit_cube(lambda p: dec(zt.expand(len(p), -1), p.to(dev)).cpu(), resolution)


def _fit_box(prior: CarPrior, b: CarBox, flipped: bool, pts: np.ndarray,
             free_world: np.ndarray | None, cfg: InstanceConfig) -> FitResult | None:
    """The latent and pose fit in one candidate box, meshed in the world with its residual."""
    free = None
    if free_world is not None:
        free = b.to_unit(free_world)
        free = free[np.all(np.abs(free) < 0.5, axis=1)]
    if cfg.fit_ground_depth_m is not None:
        below = b.to_unit(ground_points(b, cfg.fit_ground_depth_m))
        free = below if free is None else np.concatenate([free, below])
    z, loss, correction = fit_latent(prior, b.to_unit(pts), free, cfg, b.unit_scale)
    corrected = correction.apply(b)
    mesh = latent_mesh(prior, z, cfg.grid_resolution)
    if mesh is None:
        return None
    mesh.vertices = corrected.from_unit(mesh.vertices)
    # The residual judges the prior's own fit (the pipeline's threshold means that): the
    # adapted surface and the union in fit_car explain the points by construction.
    return FitResult(mesh, z, loss, corrected, flipped, surface_residual_m(mesh, pts))


def fit_car(prior: CarPrior, box: CarBox, pts: np.ndarray, origins: np.ndarray | None,
            cfg: InstanceConfig) -> FitResult | None:
    """Complete one car from its world points (and their sensor origins); None if no surface."""
    rng = np.random.default_rng(cfg.seed)
    all_pts = np.asarray(pts, dtype=np.float64)
    keep = rng.choice(len(pts), size=min(len(pts), cfg.fit_max_points), replace=False)
    pts = all_pts[keep]
    free_world = None
    if cfg.free_space and origins is not None:
        free_world = free_space_points(pts, np.asarray(origins, dtype=np.float64)[keep], cfg, rng)
    boxes = height_candidates(box, all_pts, origins, cfg.sensor_top_elevation_deg,
                              cfg.censored_height_extra_m)
    best = None
    for tall in boxes:
        fits = [f for f in (_fit_box(prior, b, flipped, pts, free_world, cfg)
                            for flipped, b in ((False, tall), (True, tall.flipped())))
                if f is not None]
        if not fits:
            continue
        # The heading by the points (residual or loss); the height by the loss, whose prior
        # term decides where the points cannot: the extra height is where nothing was seen.
        fit = min(fits, key=lambda f: f.residual_m if cfg.fit_select_by == "residual" else f.loss)
        if best is None or fit.loss < best.loss:
            best = fit
    if best is None:
        return None
    mesh, z, b = best.mesh, best.latent, best.box
    if cfg.adapt_steps > 0 or cfg.observed_union_m > 0:
        dense = rng.choice(len(all_pts), size=min(len(all_pts), cfg.observed_points), replace=False)
        dense_pts = all_pts[dense]
    if cfg.adapt_steps > 0:  # b is the corrected box: b.to_unit gives canonical coordinates
        org = None if origins is None else b.to_unit(np.asarray(origins, np.float64)[dense])
        decoder = adapt_decoder(prior, z, b.to_unit(dense_pts), org, cfg)
        adapted = latent_mesh(prior, z, cfg.grid_resolution, decoder)
        if adapted is not None:
            adapted.vertices = b.from_unit(adapted.vertices)
            mesh = adapted
    if cfg.observed_union_m > 0 and origins is not None:
        mesh = union_mesh(mesh, dense_pts, np.asarray(origins, np.float64)[dense], b,
                          cfg.observed_union_m)
    return replace(best, mesh=mesh)
