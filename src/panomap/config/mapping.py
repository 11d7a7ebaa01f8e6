"""The sections that ``panomap map`` trains with: the data, the scene's
bounds, the model, what an iteration samples, the losses, the training loop and the tiles.

Each section belongs to one concern; the owning package documents what its fields do.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from panomap.config.section import Section

# Upper bounds of the model's size fields. A scene model file carries its own model config, so
# without them a crafted file could ask for a 40000-wide MLP or 1e5 grid levels and take the
# machine's memory while it is built, before any tensor in the file is looked at. Each bound is
# far above what panomap's presets and benchmarks use (widths 64-256, 2-4 layers, 10-16 levels).
MAX_WIDTH = 4096  # an MLP layer of 4096^2 float32 is 64 MiB
MAX_LAYERS = 32
MAX_FREQUENCIES = 4096
MAX_POSITIONAL_LEVELS = 32  # 2^31 pi is already beyond float32's resolution of the cube
MAX_GRID_LEVELS = 32
MAX_GRID_FEATURES = 16
# Rows x features of a feature grid's table (levels * 2^log2_table_size * features): 2^28
# float32 numbers are 1 GiB, and training keeps two Adam moments beside it.
MAX_GRID_ENTRIES = 1 << 28
# Hidden-layer weights of both MLPs (width^2 x layers, summed): 2^27 float32 are 512 MiB, so a
# run's own config.yaml cannot ask `map --resume` to build gigabytes before its checkpoint is
# read (the widest presets use 4 x 256^2 per MLP, 2^18 each).
MAX_MLP_WEIGHTS = 1 << 27


class DataConfig(Section):
    min_range_m: float = Field(1.5, ge=0.0, description="Drop returns closer than this (ego car).")
    max_range_m: float = Field(80.0, gt=0.0, description="Drop returns farther than this.")
    remove_dynamic: bool = Field(True, description="Drop outliers (raw 1) and moving classes.")
    max_scans: int | None = Field(None, ge=1, description="Use only the first N scans.")
    min_frame_rotation_share: float = Field(
        0.8, gt=0.0, le=1.0, description="A recording's frame (Ouster, Velodyne) that covers "
        "less than this share of a full rotation (0-1: columns, or azimuth) is partial and "
        "dropped; map --keep-partial-frames keeps it.")
    # Without labels, moving objects are found by the rays of other scans (panomap.dynamic).
    free_space_removal: bool = Field(True, description="Unlabelled scans: drop returns that "
                                     "nearby scans see through (moving objects).")
    free_space_window: int = Field(9, ge=1, description="Scans before and after that vote.")
    free_space_votes: int = Field(1, ge=1, description="Votes that make a return moving.")
    free_space_margin_m: float = Field(0.5, ge=0.0, description="Seen through: a ray reaches "
                                       "this much beyond the return, plus the ratio below.")
    free_space_margin_ratio: float = Field(0.05, ge=0.0, description="... of its range.")
    free_space_pixel_deg: float = Field(0.5, gt=0.0, description="Range-image pixel.")
    free_space_max_range_m: float = Field(50.0, gt=0.0,
                                          description="Farther returns are not tested.")


class SceneConfig(Section):
    bounds_min_m: tuple[float, float, float] | None = Field(
        None, description="G_min; None = from the poses minus max_range_m."
    )
    bounds_max_m: tuple[float, float, float] | None = Field(
        None, description="G_max; None = from the poses plus max_range_m."
    )


class ModelConfig(Section):
    """The scene model: an encoding feeding an SDF MLP and a parallel semantic MLP."""

    encoding: Literal["fourier", "positional", "learnable_fourier", "none", "hash_grid",
                      "sparse_grid"] = "hash_grid"
    fourier_sigma: float = Field(
        8.0, gt=0.0, description="Std of B in cycles per unit of the normalised cube [-1,1]^3."
    )
    num_frequencies: int = Field(128, ge=1, le=MAX_FREQUENCIES, description="Rows m of B.")
    positional_levels: int = Field(10, ge=1, le=MAX_POSITIONAL_LEVELS)
    # SDF 32 wide: with the hash grid holding the detail, 64 gave the same F-scores at 1.5x the
    # step time. The semantic head stays 64 wide: at 32 it learnt too slowly on short budgets
    # (docs/benchmarks-log/speed.md, 2026-12-24).
    hidden_dim: int = Field(32, ge=1, le=MAX_WIDTH, description="Width of the SDF MLP.")
    num_hidden_layers: int = Field(2, ge=1, le=MAX_LAYERS,
                                   description="Hidden layers of the SDF MLP.")
    semantic_hidden_dim: int = Field(64, ge=1, le=MAX_WIDTH,
                                     description="Width of the semantic MLP.")
    semantic_num_hidden_layers: int = Field(2, ge=1, le=MAX_LAYERS,
                                            description="Hidden layers, semantic MLP.")
    activation: Literal["relu", "sine"] = "relu"
    num_classes: int = Field(20, ge=2, le=256, description="Train ids are stored as uint8.")
    # Local-feature encodings (hash_grid, sparse_grid): see panomap.scene.hash_grid / sparse_grid.
    grid_levels: int = Field(10, ge=1, le=MAX_GRID_LEVELS,
                             description="Resolution levels of the feature grid.")
    grid_coarsest_cell_m: float = Field(3.2, gt=0.0, description="Cell size of the coarsest level.")
    grid_finest_cell_m: float = Field(0.1, gt=0.0, description="Cell size of the finest level.")
    grid_log2_table_size: int = Field(16, ge=8, le=24, description="Rows per level, log2.")
    grid_features_per_level: int = Field(2, ge=1, le=MAX_GRID_FEATURES,
                                         description="Features per grid node.")
    grid_sparse_band_m: float = Field(
        0.3, gt=0.0, description="sparse_grid: allocate nodes this far along the normals."
    )
    save_dtype: Literal["float32", "float16"] = Field(
        "float16", description="Precision of the saved grid features (the query map's size)."
    )

    @model_validator(mode="after")
    def _mlps_fit(self) -> ModelConfig:
        weights = (self.hidden_dim ** 2 * self.num_hidden_layers
                   + self.semantic_hidden_dim ** 2 * self.semantic_num_hidden_layers)
        if weights > MAX_MLP_WEIGHTS:
            raise ValueError(
                f"hidden_dim^2 x num_hidden_layers + semantic_hidden_dim^2 x "
                f"semantic_num_hidden_layers is {weights:,} weights, above the bound of "
                f"{MAX_MLP_WEIGHTS:,} (512 MiB of float32)")
        return self

    @model_validator(mode="after")
    def _grid_table_fits(self) -> ModelConfig:
        if self.encoding not in ("hash_grid", "sparse_grid"):
            return self
        entries = self.grid_levels * (1 << self.grid_log2_table_size) \
            * self.grid_features_per_level
        if entries > MAX_GRID_ENTRIES:
            raise ValueError(
                f"grid_levels x 2^grid_log2_table_size x grid_features_per_level is {entries:,} "
                f"numbers, above the bound of {MAX_GRID_ENTRIES:,} (1 GiB of float32)")
        return self


class SamplingConfig(Section):
    """What one training iteration sees (see panomap.scene.sampling)."""

    keyframe_every: int = Field(3, ge=1, description="Every n-th scan is a keyframe.")
    surface_points_per_iter: int = Field(4096, ge=1, description="N_g of the paper.")
    instance_points_per_iter: int = Field(
        512, ge=0, description="n_o: of the N_g, drawn near instance classes."
    )
    instance_train_ids: tuple[int, ...] = Field(
        (1, 2, 3, 4, 5, 16, 18, 19),
        description="Train ids of 'instances' (vehicles, trunk, pole, traffic-sign).",
    )
    instance_radius_m: float = Field(0.5, ge=0.0, description="Vicinity of an instance point.")
    off_surface_points_per_iter: int | None = Field(
        1024, ge=0, description="Off-surface points per iteration; None = as many as N_g."
    )
    replay_old_fraction: float = Field(0.75, ge=0.0, le=1.0)
    off_surface_global: float = Field(0.55, ge=0.0, le=1.0, description="lambda_g")
    off_surface_local: float = Field(0.35, ge=0.0, le=1.0, description="lambda_l")
    off_surface_near: float = Field(0.10, ge=0.0, le=1.0, description="lambda_n")
    near_surface_sigma_m: float = Field(
        0.1,
        gt=0.0,
        description="sigma_h in world METRES: near-surface offsets h ~ N(0, sigma_h) per axis.",
    )
    keyframe_voxel_size_m: float | None = Field(
        0.1, gt=0.0, description="Keep one return per voxel of a keyframe; None = all returns."
    )
    normal_knn: int = Field(16, ge=3, description="Neighbours for per-scan Open3D normals.")
    normal_radius_m: float = Field(1.0, gt=0.0, description="Max radius for normals.")
    replay_voxel_size_m: float = Field(0.2, gt=0.0)
    replay_points_per_voxel: int = Field(2, ge=1, description="Reservoir size per voxel.")
    replay_max_points: int = Field(1_000_000, ge=1, description="Hard cap of the replay memory.")
    ray_near_samples: int = Field(3, ge=0, description="Ray samples near each hit (0 = off).")
    ray_free_samples: int = Field(1, ge=0, description="Free-space ray samples per hit.")
    ray_near_sigma_m: float = Field(0.15, gt=0.0, description="Std of the near ray offsets.")
    ray_behind_samples: int = Field(1, ge=0, description="Ray samples behind each hit.")
    ray_behind_m: float = Field(0.6, gt=0.0, description="How far behind the hit they reach.")
    ray_points_per_iter: int | None = Field(
        None, ge=1, description="Surface points whose rays are sampled; None = all of N_g."
    )
    ray_normal_correction: bool = Field(
        True, description="Near targets = offset x |cos| to the normal (tangent-plane distance)."
    )

    @model_validator(mode="after")
    def _fractions_sum_to_one(self) -> SamplingConfig:
        total = self.off_surface_global + self.off_surface_local + self.off_surface_near
        if abs(total - 1.0) > 1e-6:
            raise ValueError(
                "off_surface_global + off_surface_local + off_surface_near must be 1, "
                f"not {total:g}"
            )
        return self


class LossConfig(Section):
    """Weights of eq. (14); SDF values enter the losses in metres."""

    eikonal_weight: float = Field(0.1, ge=0.0)
    eikonal_points_per_iter: int | None = Field(
        1024, ge=0, description="Off-surface points that get the eikonal term; None = all."
    )
    surface_weight: float = Field(0.0, ge=0.0, description="Per metre of |F| on the surface.")
    normal_weight: float = Field(0.0, ge=0.0)
    off_surface_weight: float = Field(0.0, ge=0.0)
    off_surface_alpha_per_m: float = Field(
        50.0, gt=0.0, description="alpha of psi = exp(-alpha |F|), F in metres."
    )
    semantic_weight: float = Field(0.1, ge=0.0)
    ray_weight: float = Field(1.0, ge=0.0, description="BCE on the ray samples (SHINE/PIN-SLAM).")
    ray_sigmoid_scale_m: float = Field(
        0.08, gt=0.0, description="s of the BCE between sigmoid(F/s) and sigmoid(target/s)."
    )
    gradient: Literal["analytic", "finite_difference"] = Field(
        "finite_difference",
        description="SDF gradient for the eikonal/normal terms (FD: no 2nd backward)."
    )
    finite_difference_step_m: float = Field(0.05, gt=0.0, description="Central-difference step.")
    normal_points_per_iter: int | None = Field(
        None, ge=0, description="Surface points that get the normal term; None = all."
    )


class TrainConfig(Section):
    iterations_per_keyframe: int = Field(8, ge=1, description="The paper's 'epochs'.")
    final_iterations: int = Field(
        240, ge=0, description="Extra iterations over the whole replay memory after the stream."
    )
    learning_rate: float = Field(1e-2, gt=0.0)
    final_lr_fraction: float = Field(
        1.0, gt=0.0, le=1.0, description="The step size at the end of the final pass, as a "
        "fraction of learning_rate (cosine decay over the pass; 1 = constant).")
    checkpoint_every_keyframes: int = Field(10, ge=1)
    seed: int = 0
    device: Literal["auto", "cpu", "cuda"] = "auto"
    num_threads: int | str | None = Field(
        "auto", description="CPU threads of every stage (training, meshing, queries, eval, "
        "instances): a number, or auto / None: the cores the load average leaves free.")
    export_points_voxel_m: float | None = Field(
        0.25, gt=0.0, description="Map points kept in the query map: one per voxel; None = all."
    )

    @field_validator("num_threads")
    @classmethod
    def _threads(cls, v: int | str | None) -> int | str | None:
        if v is None or v == "auto" or (isinstance(v, int) and v >= 1):
            return v
        raise ValueError("must be a positive number of threads or 'auto'")


class TilesConfig(Section):
    """Spatial tiles of one map (see panomap.tiles); ``size_m: null`` is one untiled model."""

    size_m: float | None = Field(None, gt=0.0, description="Side of a square xy tile; None = off.")
    overlap_m: float = Field(
        10.0, ge=0.0, description="Each tile trains on points up to this far beyond its core."
    )
    origin_m: tuple[float, float] = Field(
        (0.0, 0.0), description="A tile corner; the grid is anchored in the world, not the drive."
    )
    min_points: int = Field(
        200, ge=1, description="A keyframe trains a tile when this many of its points fall in it."
    )
    z_margin_m: float = Field(2.0, ge=0.0, description="Tile box = surveyed z range +- this.")
    max_retries: int = Field(3, ge=0, description="Ray retries of a tile whose worker died.")

    @model_validator(mode="after")
    def _overlap_fits(self) -> TilesConfig:
        if self.size_m is not None and self.overlap_m > self.size_m / 2:
            raise ValueError(f"overlap_m ({self.overlap_m:g}) must be at most half of size_m "
                             f"({self.size_m:g})")
        return self
