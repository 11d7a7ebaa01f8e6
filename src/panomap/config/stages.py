"""The sections of the stages around the map: meshing, evaluation, instance completion and the
category prior it uses, and the simulated city.

Each section belongs to one concern; the owning package documents what its fields do.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from panomap.config.mapping import MAX_LAYERS, MAX_WIDTH
from panomap.config.section import Section


class MeshConfig(Section):
    """Marching cubes on the paper's anisotropic grid (see panomap.mesh)."""

    resolution_m: float = Field(0.1, gt=0.0, description="Marching-cubes cell size.")
    color_by: Literal["nearest", "field", "height", "normal"] = Field(
        "nearest", description="Vertex class: nearest labelled map point, or the semantic head; "
        "or no class, coloured by height or normal (a map without labels falls back to height)."
    )
    coarse_to_fine: bool = Field(True, description="Refine only cells near the zero level.")
    coarse_factor: int = Field(8, ge=1, description="Coarsest step in cells; a power of two.")
    refine_safety: float = Field(
        1.5, gt=0.0, description="Keep a cell if all corners are within this x its diagonal."
    )
    z_pad_cells: int = Field(2, ge=0, description="Cells added below Z_min and above Z_max.")
    mask_distance_m: float | None = Field(
        0.2, gt=0.0, description="Mesh only cells this close to a map point; None = everywhere."
    )
    tile_cells: int = Field(128, ge=8, description="x/y tile size; bounds the memory.")
    confidence_radius_m: float = Field(
        0.5, gt=0.0, description="Vertex confidence: count the map points within this radius.")
    confidence_full_points: int = Field(
        12, ge=1, description="Map points within the radius that make confidence 1 (a surface "
        "seen all over: about pi r^2 / export_points_voxel_m^2).")
    # 0.3: on the small city it lifts P@0.1 by 3 points for 0.2 points of R@0.1 (the sweep in
    # docs/benchmarks-log/quality.md "Vertex confidence"); higher levels cost thin poles.
    min_confidence: float = Field(
        0.3, ge=0.0, le=1.0, description="Faces whose mean vertex confidence is below this are "
        "dropped or marked (low_confidence); 0 keeps and marks nothing.")
    low_confidence: Literal["drop", "mark"] = Field(
        "drop", description="drop: remove those faces; mark: keep them, their colour greyed.")
    query_chunk_points: int = Field(262_144, ge=1024)


class EvalConfig(Section):
    """Reconstruction and semantic evaluation (see panomap.eval)."""

    threshold_m: float = Field(0.5, gt=0.0, description="The paper's P/R/F threshold.")
    num_sample_points: int = Field(1_000_000, ge=1, description="Samples per side.")
    prbonn_thresholds_m: tuple[float, ...] = Field((0.1, 0.2), description="PRBonn P/R/F.")
    prbonn_down_sample_m: float = Field(0.05, gt=0.0, description="PRBonn voxel size.")
    prbonn_truncation_m: float = Field(0.5, gt=0.0, description="PRBonn outlier truncation.")
    surface_thresholds_m: tuple[float, ...] = Field(
        (0.05, 0.1, 0.2), description="Protocol surface P/R/F (precision against the GT mesh).")
    surface_confidence_levels: tuple[float, ...] = Field(
        (), description="Also score the mesh's faces at or above each vertex confidence level.")
    miou_max_points: int | None = Field(
        1_000_000, ge=1, description="Labelled GT points for mIoU (random subset); None = all."
    )
    seed: int = 0


class InstanceConfig(Section):
    min_points: int = Field(100, ge=1, description="Skip cars seen with fewer points.")
    prior_path: str = Field("priors/car.safetensors", description="The trained category prior.")
    fit_iterations: int = Field(100, ge=0, description="Adam steps on z per heading.")
    fit_learning_rate: float = Field(5e-3, gt=0.0)
    fit_max_points: int = Field(1500, ge=10, description="Observed points used per car.")
    free_space: bool = Field(False, description="Free-space samples on sensor rays (BENCHMARKS).")
    free_space_weight: float = Field(1.0, ge=0.0)
    grid_resolution: int = Field(64, ge=8, description="Marching-cubes cells per unit cube.")
    min_length_m: float = Field(3.8, gt=0.0, description="Sparse cars' boxes grow to this.")
    min_width_m: float = Field(1.7, gt=0.0)
    min_height_m: float = Field(1.4, gt=0.0)
    box_margin_m: float = Field(0.2, ge=0.0, description="Scene faces this near a box go.")
    fit_pose: bool = Field(True, description="Refine the box's yaw, centre and scale in the fit.")
    fit_mirror: bool = Field(True, description="Use each point's left-right mirror image too.")
    max_fit_residual_m: float = Field(
        0.08, gt=0.0, description="A completion farther than this (mean distance of the car's "
        "points to it) is not pasted: the scene's own faces stay, tagged with the car's id.")
    ground_radius_m: float = Field(3.5, gt=0.0, description="Ground points this near a car "
                                   "give its box's floor.")
    free_space_per_point: int = Field(1, ge=1, description="Free-space samples per hit's ray.")
    free_space_range_m: tuple[float, float] = Field(
        (0.1, 1.5), description="Their distances before the hit along the ray (min, max).")
    fit_pose_learning_rate: float = Field(
        3e-2, gt=0.0, description="Adam's step for the box's yaw (rad), shift and log-scale.")
    fit_pose_weight: float = Field(
        1e-3, ge=0.0, description="Weight of the pose penalty, in units of the mean |SDF| term.")
    fit_yaw_sigma_rad: float = Field(0.17, gt=0.0, description="A detector's typical yaw error "
                                     "(the pose penalty's standard deviation).")
    fit_shift_sigma_m: float = Field(0.3, gt=0.0, description="Its typical centre error.")
    fit_scale_sigma: float = Field(0.1, gt=0.0, description="Its typical relative size error.")
    seed: int = Field(0, description="Seed of the random subset of a car's points.")
    fit_ground_depth_m: float | None = Field(
        0.03, ge=0.0, description="Points this far below the box's floor (the ground) are free "
        "space for the fit: cars stand on the ground. None = off.")
    sensor_top_elevation_deg: float = Field(
        2.0, description="The sensor's highest beam (the HDL-64E's): a car whose highest hits "
        "come from it, on a vertical wall, may be taller than its points show.")
    censored_height_extra_m: tuple[float, ...] = Field(
        (0.2, 0.4, 0.6, 0.8), description="Such a car's box is also fitted this much taller "
        "(standing on the same floor); the height with the lowest fit loss wins. () = off.")
    fit_select_by: Literal["residual", "loss"] = Field(
        "residual", description="Of the box's two headings, keep the fit whose surface lies "
        "nearest the car's points (mean distance, m), or the one with the lower fit loss. The "
        "extra heights are chosen by the loss either way (BENCHMARKS.md).")
    observed_union_m: float = Field(
        0.1, ge=0.0, description="The completion's faces this near the car's points (or their "
        "mirror images) give way to a mesh of those points, and faces the sensor saw through "
        "go (BENCHMARKS.md); 0 = the prior's surface alone.")
    observed_points: int = Field(8000, ge=10, description="Points the union and the "
                                 "adaptation use per car (random subset).")
    adapt_steps: int = Field(0, ge=0, description="Fine-tune a copy of the decoder on each car "
                             "for this many Adam steps (test-time adaptation); 0 = off.")
    adapt_learning_rate: float = Field(3e-4, gt=0.0, description="Its step size.")
    adapt_anchor_weight: float = Field(
        0.3, ge=0.0, description="Weight holding the adapted SDF to the prior's away from the "
        "points.")
    adapt_surface_points: int = Field(1500, ge=1, description="Observed points per adaptation "
                                      "step (their mirror images come on top).")
    adapt_free_points: int = Field(1500, ge=1, description="Free-space samples per step.")
    adapt_anchor_points: int = Field(1500, ge=1, description="Prior-anchor samples per step.")
    adapt_free_weight: float = Field(1.0, ge=0.0, description="Weight of the free-space hinge.")
    adapt_anchor_clear: float = Field(
        0.04, gt=0.0, description="Anchors lie this far (unit-cube units, ~0.2 m on a 4.5 m "
        "car) from any observed point.")
    adapt_free_range: tuple[float, float] = Field(
        (0.02, 0.3), description="Free-space samples' unit-cube distances before each hit.")


class PriorConfig(Section):
    """Training the DeepSDF-style car prior (``panomap prior train``; see panomap.instance)."""

    cars: str = Field("synthetic", description="'synthetic' or a ShapeNetCore car folder.")
    shapes: int = Field(300, ge=2, description="Training shapes.")
    samples_per_shape: int = Field(50_000, ge=1000, description="Cached SDF samples per shape.")
    epochs: int = Field(400, ge=1, description="Passes over the shapes.")
    latent_dim: int = Field(64, ge=1, le=MAX_WIDTH, description="Size of a shape's latent code.")
    hidden_dim: int = Field(128, ge=8, le=MAX_WIDTH, description="Width of the decoder MLP.")
    num_layers: int = Field(6, ge=2, le=MAX_LAYERS,
                            description="Hidden layers (the skip re-enters half-way).")
    points_per_shape: int = Field(1024, ge=64, description="Samples per shape per step.")
    shapes_per_batch: int = Field(8, ge=1, description="Shapes in one step.")
    time_limit_min: float | None = Field(
        None, gt=0.0, description="Train at most this long (the learning rate decays over it)."
    )
    decoder_learning_rate: float = Field(1e-3, gt=0.0, description="Adam's step, decoder.")
    latent_learning_rate: float = Field(2e-3, gt=0.0, description="Adam's step, latent codes.")
    final_lr_fraction: float = Field(
        0.05, gt=0.0, le=1.0, description="The cosine decay ends at this x the learning rates.")
    latent_init_std: float = Field(0.01, gt=0.0, description="Std of the initial codes.")
    latent_sigma: float = Field(
        100.0, gt=0.0, description="Prior std of a code: the penalty is ||z||^2 / sigma^2.")
    clamp_delta: float = Field(
        0.1, gt=0.0, description="delta of the clamped L1 loss, in unit-cube units.")
    checkpoint_every_s: float = Field(60.0, gt=0.0, description="Write the prior this often.")
    seed: int = 0


class SimConfig(Section):
    """The synthetic city (see panomap.sim.presets for what each preset holds)."""

    preset: str = Field("small", description="tiny (tests), small (the demo) or city (1 km).")
    seed: int = Field(0, ge=0, description="Same seed, same bytes.")
    num_scans: int | None = Field(None, ge=1, description="None = the preset's own count.")
