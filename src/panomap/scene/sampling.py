"""One iteration's training points: on-surface (with semantic importance) and three-layer off.

On-surface (paper §Sampling): ``N_g`` points per iteration. ``n_o`` of them come from the vicinity
of instance classes (our reading of "N_g on-surface points within a vicinity of n_o points of
instances": n_o of the N_g are drawn from points near cars, poles, trunks and signs, so small
things are not drowned by roads and walls). Of the rest, ``replay_old_fraction`` (75 %) comes from
the replay memory of previous keyframes and the remainder (25 %) from the newest keyframe.

Off-surface, three layers in the normalised cube (proportions lambda_g, lambda_l, lambda_n):
global uniform in [-1,1]^3; local uniform in the current local bounds b_l, b_u of eq. (11);
near-surface pairs p + h and p - h around batch surface points, h ~ N(0, sigma_h) with sigma_h in
metres. A layer with proportion 0 is switched off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.config import SamplingConfig
from panomap.scene.normalize import Normalizer


@dataclass
class Batch:
    surf_xyz: np.ndarray  # (Ns,3) unit cube
    surf_normal: np.ndarray  # (Ns,3)
    surf_label: np.ndarray  # (Ns,) uint8
    off_xyz: np.ndarray  # (No,3) unit cube, ordered global | local | near
    counts: dict[str, int]


def layer_counts(total: int, cfg: SamplingConfig) -> dict[str, int]:
    """Off-surface points per layer; rounding leftovers go to the largest layer."""
    fr = {"global": cfg.off_surface_global, "local": cfg.off_surface_local,
          "near": cfg.off_surface_near}
    counts = {k: int(np.floor(total * v)) for k, v in fr.items()}
    counts[max(fr, key=fr.get)] += total - sum(counts.values())
    return counts


class Pool:
    """Points to draw from: concatenated arrays plus index lists for the sub-pools."""

    def __init__(self, memory: dict[str, np.ndarray], newest: dict[str, np.ndarray]):
        self.n_old = len(memory["xyz"])
        keys = ("xyz", "normal", "label", "near_instance")
        self.arrays = {k: np.concatenate([memory[k], newest[k]]) for k in keys}
        n = len(self.arrays["xyz"])
        self.new_idx = np.arange(self.n_old, n)
        self.instance_idx = np.flatnonzero(self.arrays["near_instance"])


class Sampler:
    def __init__(self, cfg: SamplingConfig, norm: Normalizer):
        self.cfg = cfg
        self.norm = norm
        self.off_total = (
            cfg.surface_points_per_iter
            if cfg.off_surface_points_per_iter is None
            else cfg.off_surface_points_per_iter
        )

    def surface_indices(self, pool: Pool, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
        n_g = self.cfg.surface_points_per_iter
        n_inst = min(self.cfg.instance_points_per_iter, n_g) if len(pool.instance_idx) else 0
        rest = n_g - n_inst
        n_old = int(round(rest * self.cfg.replay_old_fraction)) if pool.n_old else 0
        if len(pool.new_idx) == 0:
            n_old = rest
        n_new = rest - n_old
        parts = [
            pool.instance_idx[rng.integers(0, len(pool.instance_idx), n_inst)] if n_inst else [],
            rng.integers(0, pool.n_old, n_old) if n_old else [],
            pool.new_idx[rng.integers(0, len(pool.new_idx), n_new)] if n_new else [],
        ]
        idx = np.concatenate([np.asarray(p, dtype=np.int64) for p in parts])
        return idx, {"instance": n_inst, "old": n_old, "new": n_new}

    def off_surface(
        self, surf_unit: np.ndarray, local_lo: np.ndarray, local_hi: np.ndarray,
        rng: np.random.Generator,
    ) -> tuple[np.ndarray, dict]:
        c = layer_counts(self.off_total, self.cfg)
        glob = rng.uniform(-1.0, 1.0, (c["global"], 3))
        local = rng.uniform(local_lo, local_hi, (c["local"], 3))
        half = (c["near"] + 1) // 2
        centres = surf_unit[rng.integers(0, len(surf_unit), half)] if len(surf_unit) else (
            np.zeros((half, 3))
        )
        h = rng.normal(0.0, self.cfg.near_surface_sigma_m / self.norm.half_extent_m, (half, 3))
        near = np.concatenate([centres + h, centres - h])[: c["near"]]
        off = np.concatenate([glob, local, near]).astype(np.float32)
        return np.clip(off, -1.0, 1.0), c

    def sample(
        self, pool: Pool, local_lo: np.ndarray, local_hi: np.ndarray, rng: np.random.Generator
    ) -> Batch:
        idx, counts = self.surface_indices(pool, rng)
        a = pool.arrays
        surf = self.norm.to_unit(a["xyz"][idx])
        off, off_counts = self.off_surface(surf, local_lo, local_hi, rng)
        return Batch(surf, a["normal"][idx], a["label"][idx], off, {**counts, **off_counts})
