"""``map --odometry kiss-icp``: the section of the poses estimated from the scans (see
:mod:`panomap.odometry`; the remedies' measurements are in docs/benchmarks-log/odometry.md)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from panomap.config.section import Section


class OdometryConfig(Section):
    """``map --odometry kiss-icp``: poses estimated from the scans (see panomap.odometry)."""

    min_range_m: float = Field(1.5, ge=0.0, description="KISS-ICP ignores closer returns.")
    max_range_m: float = Field(80.0, gt=0.0, description="KISS-ICP ignores farther returns.")
    voxel_size_m: float | None = Field(
        None, gt=0.0, description="KISS-ICP's map voxel; None = max_range_m / 100, as it does.")
    deskew: bool = Field(False, description="Motion-compensate with per-point times (needs "
                         "them; simulated and KITTI scans are already deskewed).")
    max_correction_m: float = Field(
        2.0, gt=0.0, description="A scan whose ICP result moves further than this from the "
        "constant-velocity guess did not converge.")
    max_correction_deg: float = Field(20.0, gt=0.0, description="The same, in rotation.")
    min_points: int = Field(100, ge=1, description="Fewer returns in range: cannot register.")
    ground: Literal["keep", "thin", "remove"] = Field(
        "thin", description="The ground in the points ICP aligns: as KISS-ICP has it, thinned "
        "to ground_keep_fraction, or removed (from the local map too).")
    ground_keep_fraction: float = Field(0.1, ge=0.0, le=1.0,
                                        description="ground = thin keeps this share of it.")
    ground_cell_m: float = Field(2.0, gt=0.0, description="Cell of the local-lowest ground test.")
    ground_height_m: float = Field(0.3, gt=0.0,
                                   description="Returns this close above their cell's lowest "
                                   "are ground.")
    initial_guesses: Literal["constant_velocity", "multi"] = Field(
        "constant_velocity", description="Start ICP from the constant-velocity guess only, or "
        "also from no motion and the guess shifted by guess_shift_m, keeping the best residual.")
    guess_shift_m: float = Field(1.0, gt=0.0, description="How far the extra guesses are moved.")
    residual_max_m: float = Field(1.0, gt=0.0,
                                  description="Residuals are truncated here (outliers count "
                                  "this much, not more).")
    stall_ratio: float = Field(0.3, gt=0.0, lt=1.0,
                               description="Warn when a step is below this share of the motion "
                               "model's.")
    jump_ratio: float = Field(2.0, gt=1.0,
                              description="Warn when a step is above this multiple of it.")
    min_motion_m: float = Field(0.1, ge=0.0, description="Steps of a car this slow are neither "
                                "stalls nor jumps (a stop is no fault).")
    residual_outlier: float = Field(3.0, gt=1.0,
                                    description="Warn when a scan's residual is this many times "
                                    "the run's median.")
    # Refinement against the trained map (panomap.odometry.refine, panomap.run.refine).
    refine_rounds: int = Field(3, ge=0, description="`map --odometry`: refine every pose "
                               "against the map and map again, this many times (0: off).")
    refine_iterations: int = Field(5, ge=1, description="Gauss-Newton steps per scan.")
    refine_points: int = Field(3000, ge=6, description="Returns per scan it uses.")
    refine_max_range_m: float = Field(40.0, gt=0.0, description="Farther returns are not used.")
    refine_fd_step_m: float = Field(0.05, gt=0.0, description="The SDF gradient's difference "
                                    "step.")
    refine_max_sdf_m: float = Field(0.3, gt=0.0, description="Returns farther from the map's "
                                    "surface are left out of a step.")
    refine_max_move_m: float = Field(0.1, gt=0.0, description="A refinement moving a pose "
                                     "further is the map's error: the pose is kept.")
    refine_max_turn_deg: float = Field(1.0, gt=0.0, description="The same, in rotation.")
