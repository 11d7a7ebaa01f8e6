"""The small pose correction the fit refines with a car's latent code.

A detector's box is wrong by a few degrees, decimetres and per cent. The fit corrects it in the
box's unit cube with a yaw, a shift and an isotropic scale, held near zero by a Gaussian penalty
whose standard deviations are a detector's typical errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from panomap.instance.box import CarBox


@dataclass(frozen=True)
class PoseCorrection:
    """A correction of a box in its unit cube: unit point u = scale * R_z(yaw) q + shift, for q
    in the prior's canonical cube."""

    yaw: float = 0.0
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    log_scale: float = 0.0

    def apply(self, box: CarBox) -> CarBox:
        """The corrected box: ``corrected.from_unit(q) == box.from_unit(scale R q + shift)``."""
        centre = box.center + box.rotation() @ np.asarray(self.shift) / box.unit_scale
        return CarBox(centre, box.size * float(np.exp(self.log_scale)), box.yaw + self.yaw)

    @classmethod
    def from_vector(cls, v: np.ndarray) -> PoseCorrection:
        """From the fit's parameter vector (yaw, sx, sy, sz, log_scale)."""
        v = np.asarray(v, dtype=float)
        return cls(float(v[0]), (float(v[1]), float(v[2]), float(v[3])), float(v[4]))


def canonical(u: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """Unit-cube points into the corrected canonical cube; pose = (yaw, sx, sy, sz, log_scale)."""
    c, s = torch.cos(pose[0]), torch.sin(pose[0])
    d = u - pose[1:4]
    # q = R_z(yaw)^T (u - shift) / scale
    x = c * d[:, 0] + s * d[:, 1]
    y = -s * d[:, 0] + c * d[:, 1]
    return torch.stack([x, y, d[:, 2]], dim=1) * torch.exp(-pose[4])


def pose_penalty(pose: torch.Tensor, unit_scale: float, weight: float,
                 sigmas: tuple[float, float, float]) -> torch.Tensor:
    """``weight`` x the squared pose in units of ``sigmas`` (yaw rad, shift m, relative scale);
    ``unit_scale`` (unit-cube units per metre) converts the shift's metres."""
    yaw_sigma, shift_sigma_m, scale_sigma = sigmas
    shift_sigma = shift_sigma_m * unit_scale
    return weight * ((pose[0] / yaw_sigma) ** 2 + (pose[1:4] ** 2).sum() / shift_sigma**2
                     + (pose[4] / scale_sigma) ** 2)
