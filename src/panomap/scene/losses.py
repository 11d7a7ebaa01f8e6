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


def scene_loss(
    model: SceneModel,
    surf_xyz: torch.Tensor,
    surf_normal: torch.Tensor,
    surf_label: torch.Tensor,
    off_xyz: torch.Tensor,
    cfg: LossConfig,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss and its terms. Off-surface points after the first ``eikonal_points_per_iter``
    skip the eikonal term, so they need one forward pass and no double backward."""
    n_eik = len(off_xyz) if cfg.eikonal_points_per_iter is None else cfg.eikonal_points_per_iter
    n_eik = min(n_eik, len(off_xyz))
    # The off-surface points arrive ordered global | local | near: take the eikonal subset
    # evenly across the layers.
    perm = torch.randperm(len(off_xyz), device=off_xyz.device)
    off_grad, off_plain = off_xyz[perm[:n_eik]], off_xyz[perm[n_eik:]]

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
    labelled = surf_label > 0
    if cfg.semantic_weight > 0 and bool(labelled.any()):
        logits = model.semantic_logits(surf_xyz[labelled])
        terms["sem"] = F.cross_entropy(logits, surf_label[labelled].long())
    else:
        terms["sem"] = f_surf.new_zeros(())
    weights = {
        "eik": cfg.eikonal_weight, "surf": cfg.surface_weight, "normal": cfg.normal_weight,
        "off": cfg.off_surface_weight, "sem": cfg.semantic_weight,
    }
    total = sum(weights[k] * v for k, v in terms.items())
    return total, {k: float(v.detach()) for k, v in terms.items()}
