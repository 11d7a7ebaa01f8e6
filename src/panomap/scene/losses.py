"""The training loss L = L_sdf + L_off + L_seg of eqs. (3), (4) and (14), with SDF in metres.

Reading of the paper's "we assign a value of -1 to all points off the surface": the -1 is a
*label* marking a sample as off-surface (as opposed to 0 for on-surface samples), not a
regression target. Off-surface samples are only penalised through psi = exp(-alpha |F|), which
pushes F away from 0; regressing F to -1 would contradict the SDF being positive in the free
space the sensor looked through. The sign of F comes from the normal term: the gradient must
agree with the normal oriented towards the sensor, so F grows into free space.

The normal term uses the cosine 1 - <grad F / |grad F|, n> (the paper writes the plain dot
product; the eikonal term already holds |grad F| near 1, and the cosine cannot be lowered by
inflating the gradient). The semantic head is evaluated on the on-surface points only, as in
eq. (13); train id 0 (unlabelled, other-structure, ...) is ignored.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from panomap.config import LossConfig
from panomap.scene.model import SceneModel


def _sdf_and_grad(model: SceneModel, p_unit: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """F in metres and its gradient w.r.t. world metres (create_graph for double backward)."""
    p = p_unit.detach().requires_grad_(True)
    f = model.sdf_m(p)
    (g,) = torch.autograd.grad(f.sum(), p, create_graph=True)
    return f, g / model.half_extent_m


_AXES = torch.eye(3)


def fd_probes(p_unit: torch.Tensor, step_m: float, half_extent_m: float) -> torch.Tensor:
    """The six central-difference probes of each point (M,3) -> (6M,3): ``step_m`` along +x, +y,
    +z, then -x, -y, -z, in the normalised cube of ``half_extent_m`` metres per unit."""
    e = _AXES.to(p_unit) * (step_m / half_extent_m)
    return torch.cat([p_unit + e[i] for i in range(3)] + [p_unit - e[i] for i in range(3)])


def fd_difference(f_probes_m: torch.Tensor, step_m: float) -> torch.Tensor:
    """The (M,3) gradient in world metres from F at the :func:`fd_probes` of M points."""
    f = f_probes_m.view(6, -1)
    return (f[:3] - f[3:]).T / (2.0 * step_m)


def fd_gradient(model: SceneModel, p_unit: torch.Tensor, step_m: float) -> torch.Tensor:
    """Central-difference gradient of F w.r.t. world metres at ``p_unit`` (M,3): six plain
    forward passes instead of a double backward through the grid (`benchmarks/hash_grid.py`)."""
    probes = fd_probes(p_unit, step_m, float(model.half_extent_m))
    return fd_difference(model.sdf_m(probes), step_m)


def ray_bce(f_m: torch.Tensor, target_m: torch.Tensor, scale_m: float) -> torch.Tensor:
    """BCE between sigmoid(F/s) and sigmoid(target/s): SHINE-Mapping's loss, which trusts the
    sign everywhere but the distance only near the surface, where the projective target is good."""
    return F.binary_cross_entropy_with_logits(f_m / scale_m, torch.sigmoid(target_m / scale_m))


def scene_loss(
    model: SceneModel,
    surf_xyz: torch.Tensor,
    surf_normal: torch.Tensor,
    surf_label: torch.Tensor,
    off_xyz: torch.Tensor,
    cfg: LossConfig,
    ray_xyz: torch.Tensor | None = None,
    ray_target_m: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss and its terms. Off-surface points after the first ``eikonal_points_per_iter``
    skip the eikonal term, so they need one forward pass and no double backward."""
    n_eik = len(off_xyz) if cfg.eikonal_points_per_iter is None else cfg.eikonal_points_per_iter
    n_eik = min(n_eik, len(off_xyz))
    # The off-surface points arrive ordered global | local | near: take the eikonal subset
    # evenly across the layers.
    perm = torch.randperm(len(off_xyz), device=off_xyz.device)
    use_rays = ray_xyz is not None and len(ray_xyz) > 0 and cfg.ray_weight > 0
    if cfg.gradient == "finite_difference":
        terms, f_surf, logits, f_ray = _fd_terms(model, surf_xyz, surf_normal,
                                                 off_xyz[perm[:n_eik]], off_xyz, cfg,
                                                 ray_xyz if use_rays else None)
    else:
        terms, f_surf = _analytic_terms(model, surf_xyz, surf_normal, off_xyz[perm[:n_eik]],
                                        off_xyz[perm[n_eik:]], cfg)
        logits = None
        f_ray = model.sdf_m(ray_xyz) if use_rays else None
    if use_rays:
        terms["ray"] = ray_bce(f_ray, ray_target_m, cfg.ray_sigmoid_scale_m)
    labelled = surf_label > 0
    if cfg.semantic_weight > 0 and bool(labelled.any()):
        logits = (model.semantic_logits(surf_xyz[labelled]) if logits is None
                  else logits[labelled])
        terms["sem"] = F.cross_entropy(logits, surf_label[labelled].long())
    else:
        terms["sem"] = f_surf.new_zeros(())
    weights = {
        "eik": cfg.eikonal_weight, "surf": cfg.surface_weight, "normal": cfg.normal_weight,
        "off": cfg.off_surface_weight, "sem": cfg.semantic_weight, "ray": cfg.ray_weight,
    }
    total = sum(weights[k] * v for k, v in terms.items())
    return total, {k: float(v.detach()) for k, v in terms.items()}


def _psi(f_off: torch.Tensor, cfg: LossConfig, like: torch.Tensor) -> torch.Tensor:
    if len(f_off) == 0 or cfg.off_surface_weight == 0:
        return like.new_zeros(())
    return torch.exp(-cfg.off_surface_alpha_per_m * f_off.abs()).mean()


def _analytic_terms(model, surf_xyz, surf_normal, off_grad, off_plain, cfg):
    """The paper's terms with autograd gradients (one double backward)."""
    f_grad, g = _sdf_and_grad(model, torch.cat([surf_xyz, off_grad]))
    ns = len(surf_xyz)
    f_surf, g_surf = f_grad[:ns], g[:ns]
    f_off = torch.cat([f_grad[ns:], model.sdf_m(off_plain)]) if len(off_plain) else f_grad[ns:]
    terms = {
        "eik": (g.norm(dim=-1) - 1.0).abs().mean(),
        "surf": f_surf.abs().mean(),
        "normal": (1.0 - F.cosine_similarity(g_surf, surf_normal, dim=-1)).mean(),
        "off": torch.exp(-cfg.off_surface_alpha_per_m * f_off.abs()).mean()
        if len(f_off) else f_surf.new_zeros(()),
    }
    return terms, f_surf


def _fd_terms(model, surf_xyz, surf_normal, eik_xyz, off_xyz, cfg, ray_xyz=None):
    """The same terms with central-difference gradients. Every point of the step (surface,
    probes, off-surface, ray samples) goes through one encoding pass and one SDF MLP pass: one
    grid lookup and one table gradient per step instead of four (benchmarks/speed.py measures
    the step); the semantic logits come from the surface rows of that pass."""
    n_norm = len(surf_xyz) if cfg.normal_points_per_iter is None else cfg.normal_points_per_iter
    n_norm = min(n_norm, len(surf_xyz)) if cfg.normal_weight > 0 else 0
    probe = torch.cat([eik_xyz, surf_xyz[:n_norm]])
    step_m = float(cfg.finite_difference_step_m)
    parts = [surf_xyz, fd_probes(probe, step_m, float(model.half_extent_m))]
    if cfg.off_surface_weight > 0:
        parts.append(off_xyz)
    if ray_xyz is not None:
        parts.append(ray_xyz)
    sizes = [len(t) for t in parts]
    h = model.encoding(torch.cat(parts))
    f = torch.split(model.sdf_net(h).squeeze(-1) * model.output_scale_m, sizes)
    ns = len(surf_xyz)
    f_surf, logits = f[0], model.semantic_net(h[:ns])
    g = fd_difference(f[1], step_m) if len(probe) else None
    zero = f_surf.new_zeros(())
    f_off = f[2] if cfg.off_surface_weight > 0 else off_xyz[:0, 0]
    terms = {
        "eik": (g.norm(dim=-1) - 1.0).abs().mean() if g is not None else zero,
        "surf": f_surf.abs().mean(),
        "normal": (1.0 - F.cosine_similarity(g[len(eik_xyz):], surf_normal[:n_norm],
                                             dim=-1)).mean() if n_norm else zero,
        "off": _psi(f_off, cfg, f_surf),
    }
    return terms, f_surf, logits, (f[-1] if ray_xyz is not None else None)
