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

Ray samples (SHINE-Mapping / PIN-SLAM style free-space supervision, off unless
``ray_near_samples`` or ``ray_free_samples`` > 0): for surface points of the batch, points on the
sensor ray through them, ``ray_near_samples`` at a signed offset d ~ N(0, ray_near_sigma_m) from
the hit (d > 0 towards the sensor) and ``ray_free_samples`` uniformly between the sensor and the
hit. Their target is the projective distance to the hit along the ray; with
``ray_normal_correction`` the near ones take d |n . r| instead, the distance to the hit's tangent
plane, which is what the SDF is on a plane seen at a grazing angle (a road at 20 m).
``ray_behind_samples`` more lie behind the near band, down to ``ray_behind_m`` behind the hit,
with a negative target (PIN-SLAM samples behind the hit the same way).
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
    ray_xyz: np.ndarray | None = None  # (Nr,3) unit cube, samples on sensor rays
    ray_target_m: np.ndarray | None = None  # (Nr,) projective signed distance, metres


def layer_counts(total: int, cfg: SamplingConfig) -> dict[str, int]:
    """Off-surface points per layer; rounding leftovers go to the largest layer."""
    fr = {"global": cfg.off_surface_global, "local": cfg.off_surface_local,
          "near": cfg.off_surface_near}
    counts = {k: int(np.floor(total * v)) for k, v in fr.items()}
    counts[max(fr, key=fr.get)] += total - sum(counts.values())
    return counts


class Pool:
    """Points to draw from: concatenated arrays plus index lists for the sub-pools.

    With an ``origin`` array (the sensor position each point was seen from) in both dicts, the
    pool can also give ray samples."""

    def __init__(self, memory: dict[str, np.ndarray], newest: dict[str, np.ndarray]):
        self.n_old = len(memory["xyz"])
        keys = ("xyz", "normal", "label", "near_instance")
        if "origin" in memory and "origin" in newest:
            keys += ("origin",)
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
        batch = Batch(surf, a["normal"][idx], a["label"][idx], off, {**counts, **off_counts})
        if "origin" in a and self.cfg.ray_near_samples + self.cfg.ray_free_samples > 0:
            n = min(len(idx), self.cfg.ray_points_per_iter or len(idx))
            pick = idx[:n] if n == len(idx) else idx[rng.choice(len(idx), n, replace=False)]
            xyz, target = self.ray_samples(a["xyz"][pick], a["origin"][pick], a["normal"][pick],
                                           rng)
            batch.ray_xyz, batch.ray_target_m = self.norm.to_unit(xyz), target
            batch.counts["ray"] = len(target)
        return batch

    def ray_samples(self, hit: np.ndarray, origin: np.ndarray, normal: np.ndarray,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """World points on the rays origin -> hit and their signed distance targets (metres)."""
        c = self.cfg
        ray = hit.astype(np.float64) - origin
        length = np.linalg.norm(ray, axis=1, keepdims=True)
        d = ray / np.maximum(length, 1e-9)
        parts, targets = [], []
        if c.ray_near_samples:
            off = rng.normal(0.0, c.ray_near_sigma_m, (len(hit), c.ray_near_samples))
            off = np.minimum(off, length - 1e-3)  # never behind the sensor
            parts.append((hit[:, None, :] - off[..., None] * d[:, None, :]).reshape(-1, 3))
            scale = np.abs(np.sum(normal * d, axis=1, keepdims=True)) if c.ray_normal_correction \
                else 1.0
            targets.append((off * scale).reshape(-1))
        if c.ray_behind_samples:
            # Behind the near band, down to ray_behind_m: inside the object, negative. Without
            # them the field turns positive again a few decimetres under a road and meshes a
            # second, downward-facing sheet there (docs/benchmarks-log/quality.md, "Geometric
            # fidelity").
            lo = 2.0 * c.ray_near_sigma_m
            depth = lo + rng.random((len(hit), c.ray_behind_samples)) * max(c.ray_behind_m - lo,
                                                                             0.0)
            parts.append((hit[:, None, :] + depth[..., None] * d[:, None, :]).reshape(-1, 3))
            targets.append((-depth).reshape(-1))
        if c.ray_free_samples:
            # Uniform between the sensor and the near band; the target is the distance left.
            stop = np.maximum(length - 2.0 * c.ray_near_sigma_m, 0.0)
            t = rng.random((len(hit), c.ray_free_samples)) * stop
            parts.append((origin[:, None, :] + t[..., None] * d[:, None, :]).reshape(-1, 3))
            targets.append((length - t).reshape(-1))
        return np.concatenate(parts), np.concatenate(targets).astype(np.float32)
