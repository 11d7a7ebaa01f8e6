"""panomap's configuration: pydantic models whose field names are the YAML keys.

Units are part of the names (``max_range_m``). An unknown or misspelt key is an error that names
the key and the closest valid one, so a typo never silently falls back to a default.
Each section belongs to one concern; the owning package documents what its fields do.
"""

from __future__ import annotations

import difflib
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from panomap.errors import ConfigError

CONFIG_DIR = Path(__file__).parent / "configs"


class Section(BaseModel):
    """A config section: unknown keys are refused, assignments are validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class DataConfig(Section):
    min_range_m: float = Field(1.5, ge=0.0, description="Drop returns closer than this (ego car).")
    max_range_m: float = Field(80.0, gt=0.0, description="Drop returns farther than this.")
    remove_dynamic: bool = Field(True, description="Drop outliers (raw 1) and moving classes.")
    max_scans: int | None = Field(None, ge=1, description="Use only the first N scans.")


class ModelConfig(Section):
    """The scene model: an encoding feeding an SDF MLP and a parallel semantic MLP."""

    encoding: Literal["fourier", "positional", "learnable_fourier", "none", "hash_grid",
                      "sparse_grid"] = "fourier"
    fourier_sigma: float = Field(
        8.0, gt=0.0, description="Std of B in cycles per unit of the normalised cube [-1,1]^3."
    )
    num_frequencies: int = Field(128, ge=1, description="Rows m of B.")
    positional_levels: int = Field(10, ge=1)
    hidden_dim: int = Field(256, ge=1, description="Width of the SDF MLP.")
    num_hidden_layers: int = Field(4, ge=1, description="Hidden layers of the SDF MLP.")
    semantic_hidden_dim: int = Field(256, ge=1, description="Width of the semantic MLP.")
    semantic_num_hidden_layers: int = Field(4, ge=1, description="Hidden layers, semantic MLP.")
    activation: Literal["relu", "sine"] = "relu"
    num_classes: int = Field(20, ge=2)
    # Local-feature encodings (hash_grid, sparse_grid): see panomap.scene.hash_grid / sparse_grid.
    grid_levels: int = Field(10, ge=1, description="Resolution levels of the feature grid.")
    grid_coarsest_cell_m: float = Field(3.2, gt=0.0, description="Cell size of the coarsest level.")
    grid_finest_cell_m: float = Field(0.1, gt=0.0, description="Cell size of the finest level.")
    grid_log2_table_size: int = Field(17, ge=8, le=24, description="Rows per level, log2.")
    grid_features_per_level: int = Field(2, ge=1, description="Features per grid node.")
    grid_sparse_band_m: float = Field(
        0.3, gt=0.0, description="sparse_grid: allocate nodes this far along the normals."
    )
    save_dtype: Literal["float32", "float16"] = Field(
        "float32", description="Precision of the saved grid features (the query map's size)."
    )


class SamplingConfig(Section):
    """What one training iteration sees (see panomap.scene.sampling)."""

    keyframe_every: int = Field(3, ge=1, description="Every n-th scan is a keyframe.")
    surface_points_per_iter: int = Field(140_000, ge=1, description="N_g of the paper.")
    instance_points_per_iter: int = Field(
        6_000, ge=0, description="n_o: of the N_g, drawn near instance classes."
    )
    instance_train_ids: tuple[int, ...] = Field(
        (1, 2, 3, 4, 5, 16, 18, 19),
        description="Train ids of 'instances' (vehicles, trunk, pole, traffic-sign).",
    )
    instance_radius_m: float = Field(0.5, ge=0.0, description="Vicinity of an instance point.")
    off_surface_points_per_iter: int | None = Field(
        None, ge=0, description="Off-surface points per iteration; None = as many as N_g."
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
        None, gt=0.0, description="Keep one return per voxel of a keyframe; None = all returns."
    )
    normal_knn: int = Field(16, ge=3, description="Neighbours for per-scan Open3D normals.")
    normal_radius_m: float = Field(1.0, gt=0.0, description="Max radius for normals.")
    replay_voxel_size_m: float = Field(0.2, gt=0.0)
    replay_points_per_voxel: int = Field(4, ge=1, description="Reservoir size per voxel.")
    replay_max_points: int = Field(2_000_000, ge=1, description="Hard cap of the replay memory.")
    ray_near_samples: int = Field(0, ge=0, description="Ray samples near each hit (0 = off).")
    ray_free_samples: int = Field(0, ge=0, description="Free-space ray samples per hit.")
    ray_near_sigma_m: float = Field(0.15, gt=0.0, description="Std of the near ray offsets.")
    ray_behind_samples: int = Field(0, ge=0, description="Ray samples behind each hit.")
    ray_behind_m: float = Field(0.6, gt=0.0, description="How far behind the hit they reach.")
    ray_points_per_iter: int | None = Field(
        None, ge=1, description="Surface points whose rays are sampled; None = all of N_g."
    )
    ray_normal_correction: bool = Field(
        False, description="Near targets = offset x |cos| to the normal (tangent-plane distance)."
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

    eikonal_weight: float = Field(1.0, ge=0.0)
    eikonal_points_per_iter: int | None = Field(
        None, ge=0, description="Off-surface points that get the eikonal term; None = all."
    )
    surface_weight: float = Field(3.0, ge=0.0, description="Per metre of |F| on the surface.")
    normal_weight: float = Field(1.0, ge=0.0)
    off_surface_weight: float = Field(0.1, ge=0.0)
    off_surface_alpha_per_m: float = Field(
        50.0, gt=0.0, description="alpha of psi = exp(-alpha |F|), F in metres."
    )
    semantic_weight: float = Field(0.1, ge=0.0)
    ray_weight: float = Field(0.0, ge=0.0, description="BCE on the ray samples (SHINE/PIN-SLAM).")
    ray_sigmoid_scale_m: float = Field(
        0.08, gt=0.0, description="s of the BCE between sigmoid(F/s) and sigmoid(target/s)."
    )
    gradient: Literal["analytic", "finite_difference"] = Field(
        "analytic", description="SDF gradient for the eikonal/normal terms (FD: no 2nd backward)."
    )
    finite_difference_step_m: float = Field(0.05, gt=0.0, description="Central-difference step.")
    normal_points_per_iter: int | None = Field(
        None, ge=0, description="Surface points that get the normal term; None = all."
    )


class TrainConfig(Section):
    iterations_per_keyframe: int = Field(30, ge=1, description="The paper's 'epochs'.")
    final_iterations: int = Field(
        0, ge=0, description="Extra iterations over the whole replay memory after the stream."
    )
    learning_rate: float = Field(1e-4, gt=0.0)
    checkpoint_every_keyframes: int = Field(10, ge=1)
    seed: int = 0
    device: Literal["auto", "cpu", "cuda"] = "auto"
    num_threads: int | None = Field(None, ge=1, description="torch CPU threads; None = torch's.")
    export_points_voxel_m: float | None = Field(
        None, gt=0.0, description="Map points kept in the query map: one per voxel; None = all."
    )


class SceneConfig(Section):
    bounds_min_m: tuple[float, float, float] | None = Field(
        None, description="G_min; None = from the poses minus max_range_m."
    )
    bounds_max_m: tuple[float, float, float] | None = Field(
        None, description="G_max; None = from the poses plus max_range_m."
    )


class MeshConfig(Section):
    """Marching cubes on the paper's anisotropic grid (see panomap.mesh)."""

    resolution_m: float = Field(0.2, gt=0.0, description="Marching-cubes cell size.")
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
        0.5, gt=0.0, description="Mesh only cells this close to a map point; None = everywhere."
    )
    tile_cells: int = Field(128, ge=8, description="x/y tile size; bounds the memory.")
    query_chunk_points: int = Field(262_144, ge=1024)


class EvalConfig(Section):
    """Reconstruction and semantic evaluation (see panomap.eval)."""

    threshold_m: float = Field(0.5, gt=0.0, description="The paper's P/R/F threshold.")
    num_sample_points: int = Field(1_000_000, ge=1, description="Samples per side.")
    prbonn_thresholds_m: tuple[float, ...] = Field((0.1, 0.2), description="PRBonn P/R/F.")
    prbonn_down_sample_m: float = Field(0.05, gt=0.0, description="PRBonn voxel size.")
    prbonn_truncation_m: float = Field(0.5, gt=0.0, description="PRBonn outlier truncation.")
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


class SimConfig(Section):
    """The synthetic city (see panomap.sim.presets for what each preset holds)."""

    preset: str = Field("small", description="tiny (tests), small (the demo) or city (1 km).")
    seed: int = Field(0, ge=0, description="Same seed, same bytes.")
    num_scans: int | None = Field(None, ge=1, description="None = the preset's own count.")


class PriorConfig(Section):
    """Training the DeepSDF-style car prior (``panomap prior train``; see panomap.instance)."""

    cars: str = Field("synthetic", description="'synthetic' or a ShapeNetCore car folder.")
    shapes: int = Field(300, ge=2, description="Training shapes.")
    samples_per_shape: int = Field(50_000, ge=1000, description="Cached SDF samples per shape.")
    epochs: int = Field(400, ge=1, description="Passes over the shapes.")
    latent_dim: int = Field(64, ge=1, description="Size of a shape's latent code.")
    hidden_dim: int = Field(128, ge=8, description="Width of the decoder MLP.")
    num_layers: int = Field(6, ge=2, description="Hidden layers (the skip re-enters half-way).")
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


DEFAULT_PRESET = "cpu"


@lru_cache(maxsize=1)
def _default_preset() -> dict[str, Any]:
    return yaml.safe_load((CONFIG_DIR / f"{DEFAULT_PRESET}.yaml").read_text()) or {}


def _preset_default(name: str, section: type[Section]):
    """``Config().<name>``: the default preset's section (fields it leaves out keep the class
    defaults, which follow the paper)."""
    return Field(default_factory=lambda: section(**_default_preset().get(name, {})))


class Config(Section):
    """The whole tree. ``Config()`` is the default preset, ``configs/cpu.yaml``; a YAML file or a
    ``--set`` lists only what differs from it."""

    data: DataConfig = _preset_default("data", DataConfig)
    scene: SceneConfig = _preset_default("scene", SceneConfig)
    model: ModelConfig = _preset_default("model", ModelConfig)
    sampling: SamplingConfig = _preset_default("sampling", SamplingConfig)
    loss: LossConfig = _preset_default("loss", LossConfig)
    train: TrainConfig = _preset_default("train", TrainConfig)
    mesh: MeshConfig = _preset_default("mesh", MeshConfig)
    eval: EvalConfig = _preset_default("eval", EvalConfig)
    instance: InstanceConfig = _preset_default("instance", InstanceConfig)
    prior: PriorConfig = _preset_default("prior", PriorConfig)
    sim: SimConfig = _preset_default("sim", SimConfig)
    odometry: OdometryConfig = _preset_default("odometry", OdometryConfig)
    tiles: TilesConfig = _preset_default("tiles", TilesConfig)


def _section_fields(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """The valid field names at ``loc`` (the path of the offending key's parent)."""
    for part in loc:
        field = model.model_fields.get(str(part))
        if field is None or not isinstance(field.annotation, type):
            return []
        if not issubclass(field.annotation, BaseModel):
            return []
        model = field.annotation
    return list(model.model_fields)


def _explain(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = tuple(first["loc"])
    key = ".".join(str(p) for p in loc)
    if first["type"] == "extra_forbidden":
        valid = _section_fields(Config, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), valid, n=1, cutoff=0.5)
        hint = f"; did you mean '{close[0]}'?" if close else f"; valid keys are {', '.join(valid)}."
        return f"{source}: unknown key '{key}'{hint}"
    where = f"'{key}'" if key else "the config"
    return f"{source}: {where} is invalid: {first['msg']}."


def _merged(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def config_from_dict(data: dict[str, Any], source: str = "config") -> Config:
    """Validate a plain dict (e.g. parsed YAML) into a :class:`Config`: the default preset with
    the keys ``data`` gives replaced."""
    try:
        defaults = Config().model_dump() if data else {}
        return Config.model_validate(_merged(defaults, data))
    except ValidationError as err:
        raise ConfigError(_explain(err, source)) from None


def with_overrides(cfg: Config, source: str, **sections: dict[str, Any]) -> Config:
    """A validated copy of ``cfg`` with ``sections[name][key]`` set, e.g. from command options.

    ``model_copy(update=...)`` would skip validation; this refuses a bad value or an unknown
    section or key with the same one-sentence :class:`ConfigError` as a bad YAML file.
    """
    data = cfg.model_dump()
    for name, values in sections.items():
        data.setdefault(name, {}).update(values)
    return config_from_dict(data, source)


def with_assignments(cfg: Config, assignments: list[str] | tuple[str, ...],
                     source: str = "--set") -> Config:
    """A validated copy of ``cfg`` with ``section.key=value`` assignments applied.

    Values are read as YAML scalars or lists (``8``, ``1e-3``, ``null``, ``true``, ``[0.1, 0.2]``),
    so ``--set train.num_threads=2`` and ``--set mesh.mask_distance_m=null`` both work.
    """
    sections: dict[str, dict[str, Any]] = {}
    for item in assignments:
        key, sep, text = item.partition("=")
        section, dot, field = key.strip().partition(".")
        if not sep or not dot or not section or not field or "." in field:
            raise ConfigError(f"{source} {item!r}: write section.key=value, e.g. "
                              "train.num_threads=2.")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"{source} {item!r}: the value is not valid YAML.") from None
        sections.setdefault(section, {})[field] = value
    return with_overrides(cfg, source, **sections) if sections else cfg


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A path as given, or a preset name from ``configs/`` (e.g. ``cpu`` or ``paper.yaml``)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    preset = CONFIG_DIR / (path.name if path.suffix else f"{path.name}.yaml")
    if preset.is_file():
        return preset
    presets = ", ".join(sorted(p.stem for p in CONFIG_DIR.glob("*.yaml")))
    raise ConfigError(f"{name_or_path}: no such config file or preset (presets: {presets}).")


def load_config(name_or_path: str | Path | None = None) -> Config:
    """Load a YAML config (path or preset name) over the defaults; ``None`` gives the defaults
    (``Config()``, the cpu preset)."""
    if name_or_path is None:
        return Config()
    path = resolve_config_path(name_or_path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: is not valid YAML ({err.__class__.__name__}).") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must hold a mapping of sections, not {type(data).__name__}.")
    return config_from_dict(data, source=str(path))


def dump_config(cfg: Config, path: Path | None = None) -> str:
    """The config as YAML with every field; written to ``path`` when given (atomically)."""
    text = yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
    if path is not None:
        from panomap.io.atomic import atomic_write_text

        atomic_write_text(path, text)
    return text
