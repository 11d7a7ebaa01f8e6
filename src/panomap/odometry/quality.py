"""How well each scan registered, and the warnings a trajectory earns: ``StepQuality``.

KISS-ICP reports no score, and a locked registration looks like a fine one (a small correction,
a plausible pose), so every scan is scored here: the step it moved against the step the motion
model predicted, the residual of its off-ground points against the local map, how many of its
points found a map point within the correspondence distance. A scan is named in a warning when
its step is far below the model's (a stall: the ground-ring lock), far above it (a jump), or its
residual is an outlier against the run's median.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from panomap.config import OdometryConfig


@dataclass
class StepQuality:
    """One scan's registration: ``step_m`` moved since the previous scan, ``predicted_m`` the
    constant-velocity model's step, the ICP result's distance from that guess, the truncated
    mean residual (m) of its off-ground points, and its correspondences (``fitness``: their
    share of the registered points). ``guess`` is which starting pose won (0: the model's)."""

    scan: int
    step_m: float
    predicted_m: float
    correction_m: float
    correction_deg: float
    residual_m: float
    correspondences: int
    source_points: int
    fitness: float
    guess: int = 0
    guess_pose: np.ndarray = field(default_factory=lambda: np.eye(4), repr=False)

    def record(self) -> dict:
        """The JSON row (no pose: the trajectory files hold those)."""
        out = asdict(self)
        out.pop("guess_pose")
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in out.items()}


def warnings(steps: list[StepQuality], cfg: OdometryConfig) -> list[str]:
    """One sentence per suspicious scan, naming it: a stall, a jump, a residual outlier."""
    return [text for _, text in flagged(steps, cfg)]


def flagged(steps: list[StepQuality], cfg: OdometryConfig) -> list[tuple[int, str]]:
    """The warnings as (scan, sentence) pairs."""
    out = []
    for s in steps[1:]:
        # The first step has no model (zero velocity): judge it against the next one instead.
        model = s.predicted_m if s.scan > 1 or len(steps) < 3 else steps[2].step_m
        if max(model, s.step_m) < cfg.min_motion_m:
            continue
        if s.step_m < cfg.stall_ratio * model:
            out.append((s.scan, f"scan {s.scan}: moved {s.step_m:.3f} m where the motion model "
                                f"says {model:.3f} m (a stall: the registration may have "
                                "locked)."))
        elif model >= cfg.min_motion_m and s.step_m > cfg.jump_ratio * model:
            out.append((s.scan, f"scan {s.scan}: moved {s.step_m:.3f} m where the motion model "
                                f"says {model:.3f} m (a jump)."))
    res = np.array([s.residual_m for s in steps[1:]], float)
    ok = res[np.isfinite(res)]
    if len(ok) >= 3:
        median = float(np.median(ok))
        for s in steps[1:]:
            if np.isfinite(s.residual_m) and s.residual_m > cfg.residual_outlier * median:
                out.append((s.scan, f"scan {s.scan}: residual {s.residual_m:.3f} m, "
                                    f"{s.residual_m / median:.1f} times the run's median "
                                    f"{median:.3f} m."))
    return out


def quality_report(steps: list[StepQuality], cfg: OdometryConfig) -> dict:
    """What RUN/odometry_quality.json holds: the per-scan rows, their summary and the warnings."""
    res = np.array([s.residual_m for s in steps[1:]], float)
    ok = res[np.isfinite(res)]
    fit = np.array([s.fitness for s in steps[1:]], float)
    warned = flagged(steps, cfg)
    return {
        "scans": len(steps),
        "travel_m": float(sum(s.step_m for s in steps[1:])),
        "residual_median_m": float(np.median(ok)) if len(ok) else None,
        "residual_max_m": float(ok.max()) if len(ok) else None,
        "fitness_min": float(fit.min()) if len(fit) else None,
        "warnings": [text for _, text in warned],
        "flagged_scans": sorted({scan for scan, _ in warned}),
        "steps": [s.record() for s in steps],
    }
