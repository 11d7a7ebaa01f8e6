"""The experiments behind the paper's Tables I-IV, as data: which config, which overrides.

An :class:`Experiment` is one trained (or fused) map, scored once; its ``key`` names its run
folder and its result file, and two tables that need the same map (Table I's Fourier G+L+N at
the short length is Table II's Fourier row) share one key, so it is trained once.

Training lengths. The paper's Table I trains "5" and "30" iterations (epochs) per new chunk of
data. panomap's unit of new data is a keyframe, so the two lengths are 5 and 30 training steps
per keyframe (``train.iterations_per_keyframe``) with no final pass (``--quick``: 2 and 6).
Tables I and II use ``cpu_fourier.yaml``'s network, batch and losses at those lengths (the
previous CPU default: the paper's losses on its three-layer samples; ``cpu.yaml`` trains on ray
samples instead, so it is a row of Tables III-IV only).

Sampling ablation. A switched-off layer gives its share of the off-surface points to the layers
left on, in proportion to theirs (cpu_fourier.yaml: global 0.55, local 0.35, near 0.10), so
every row has the same number of off-surface points.

Presets (Tables III-IV) on the CPU: ``paper.yaml`` and ``authors.yaml`` are GPU settings (140k
and 160k surface points per step). :func:`cpu_scaled` keeps their network, losses, learning rate,
replay and sampling *ratios* and scales the batch down to ``surface_points`` (instance and
off-surface counts by the same factor), takes one return per 10 cm voxel of a keyframe, uses
every 3rd scan as a keyframe (the keyframes the TSDF and SIREN get) and the CPU schedule of
``cpu_fourier.yaml`` (8 steps per keyframe, then 240 over the replay memory).
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, field
from typing import Any

from panomap.config import Config, ModelConfig, load_config, with_overrides

SAMPLINGS = {"G": (True, False, False), "G+L": (True, True, False),
             "G+N": (True, False, True), "G+L+N": (True, True, True)}
PRESETS = ("paper", "authors", "cpu_fourier", "cpu")


def encodings() -> list[str]:
    """Table II's rows: every encoding ``scene.model.encoding`` accepts, in its order."""
    return list(typing.get_args(ModelConfig.model_fields["encoding"].annotation))


@dataclass(frozen=True)
class BenchSettings:
    """The sizes of one bench run; :data:`FULL` and :data:`QUICK` are the two used."""

    city: str = "small"
    seed: int = 0
    short_iterations: int = 5  # the paper's "5"
    long_iterations: int = 30  # the paper's "30"
    preset_iterations_per_keyframe: int = 8  # the CPU schedule of Tables III-IV (cpu_fourier's)
    preset_final_iterations: int = 240
    surface_points: int = 4096  # per step, for the presets scaled to the CPU
    eval_points: int = 100_000  # samples per side of the reconstruction metrics
    mesh_resolution_m: float | None = None  # None = each preset's mesh.resolution_m
    tsdf_voxel_m: float = 0.1
    growth_city: str = "city"
    growth_scans: tuple[int, ...] = (100, 300, 1000)
    extra: dict[str, Any] = field(default_factory=dict)


FULL = BenchSettings()
QUICK = BenchSettings(city="tiny", short_iterations=2, long_iterations=6,
                      preset_iterations_per_keyframe=3, preset_final_iterations=12,
                      surface_points=1024, eval_points=20_000, mesh_resolution_m=0.3,
                      growth_city="tiny",
                      growth_scans=(4, 7, 10))


@dataclass(frozen=True)
class Experiment:
    key: str  # run folder and result file name
    method: str  # panomap | siren | tsdf
    preset: str  # the config preset it starts from
    overrides: dict  # {section: {field: value}} applied to the preset
    labels: dict  # what the tables print for it (length, sampling, encoding, ...)


def sampling_fractions(layers: tuple[bool, bool, bool], base: Config) -> dict[str, float]:
    """The off-surface fractions with the switched-off layers' share spread over the rest."""
    s = base.sampling
    raw = [s.off_surface_global, s.off_surface_local, s.off_surface_near]
    kept = [r if on else 0.0 for r, on in zip(raw, layers, strict=True)]
    total = sum(kept)
    g, loc, near = (k / total for k in kept)
    return {"off_surface_global": g, "off_surface_local": loc, "off_surface_near": near}


def _t12(settings: BenchSettings, length: str, sampling: str, encoding: str) -> Experiment:
    # The paper's method (its losses on its three-layer samples) at CPU size: cpu_fourier.yaml.
    # cpu.yaml trains on ray samples instead, so it is a row of Tables III-IV, not of I-II.
    base = load_config("cpu_fourier")
    its = settings.short_iterations if length == "short" else settings.long_iterations
    over = {
        "model": {"encoding": encoding},
        "sampling": sampling_fractions(SAMPLINGS[sampling], base),
        "train": {"iterations_per_keyframe": its, "final_iterations": 0},
    }
    key = f"cpu_{its}it_{sampling.replace('+', '')}_{encoding}"
    return Experiment(key, "panomap", "cpu_fourier", over,
                      {"length": length, "iterations": its, "sampling": sampling,
                       "encoding": encoding})


def table_one(settings: BenchSettings) -> list[Experiment]:
    return [_t12(settings, length, s, "fourier") for length in ("short", "long")
            for s in SAMPLINGS]


def table_two(settings: BenchSettings) -> list[Experiment]:
    return [_t12(settings, "short", "G+L+N", enc) for enc in encodings()]


def cpu_scaled(cfg: Config, settings: BenchSettings) -> dict:
    """Overrides that run a GPU preset on the CPU with the same ratios (see module doc)."""
    s, loss = cfg.sampling, cfg.loss
    r = min(1.0, settings.surface_points / s.surface_points_per_iter)

    def scaled(n: int | None) -> int | None:
        return None if n is None else max(int(round(n * r)), 0)

    return {
        "sampling": {
            "surface_points_per_iter": scaled(s.surface_points_per_iter),
            "instance_points_per_iter": scaled(s.instance_points_per_iter),
            "off_surface_points_per_iter": scaled(s.off_surface_points_per_iter),
            "keyframe_voxel_size_m": s.keyframe_voxel_size_m or 0.1, "keyframe_every": 3,
        },
        "loss": {"eikonal_points_per_iter": scaled(loss.eikonal_points_per_iter)},
        "train": {"iterations_per_keyframe": settings.preset_iterations_per_keyframe,
                  "final_iterations": settings.preset_final_iterations, "num_threads": 1},
    }


def preset_experiments(settings: BenchSettings) -> list[Experiment]:
    """Tables III-IV: TSDF, SIREN and each panomap preset, all on the same keyframes."""
    out = [Experiment("tsdf", "tsdf", "cpu", {}, {"method": f"TSDF {settings.tsdf_voxel_m:g} m"}),
           Experiment("siren", "siren", "cpu_fourier",
                      cpu_scaled(load_config("cpu_fourier"), settings),
                      {"method": "SIREN"})]
    for name in PRESETS:
        over = cpu_scaled(load_config(name), settings)
        out.append(Experiment(f"preset_{name}", "panomap", name, over,
                              {"method": f"panomap ({name}.yaml)"}))
    return out


def experiment_config(exp: Experiment, settings: BenchSettings) -> Config:
    """The experiment's full config: its preset, its overrides and the bench's eval size."""
    over = {k: dict(v) for k, v in exp.overrides.items()}
    # PRBonn's own thresholds (0.1, 0.2 m) and the paper's 0.5 m; the paper protocol reports
    # P/R/F at the same extra thresholds from its distances (Table I's F@0.1).
    over.setdefault("eval", {}).update(num_sample_points=settings.eval_points,
                                       prbonn_thresholds_m=(0.1, 0.2, 0.5))
    if settings.mesh_resolution_m is not None:
        over.setdefault("mesh", {})["resolution_m"] = settings.mesh_resolution_m
    over.setdefault("train", {}).setdefault("num_threads", 1)
    return with_overrides(load_config(exp.preset), f"bench experiment {exp.key}", **over)


def experiment_phases(settings: BenchSettings) -> tuple[list[Experiment], list[Experiment]]:
    """Every experiment once (shared keys deduplicated), in two phases with Table III's growth
    curve between them, cheapest first so that an interrupted run has something in every
    table: the baselines and cpu.yaml, the short length (Tables I and II); then the big
    networks of paper and authors and the long length of Table I."""
    t1, t2, presets = table_one(settings), table_two(settings), preset_experiments(settings)
    by_key = {e.key: e for e in presets}
    first = ([by_key["tsdf"], by_key["preset_cpu"], by_key["siren"]]
             + [e for e in t1 if e.labels["length"] == "short"] + t2)
    second = ([by_key["preset_paper"], by_key["preset_authors"]]
              + [e for e in t1 if e.labels["length"] == "long"] + presets)
    seen: dict[str, Experiment] = {}
    phases: tuple[list[Experiment], list[Experiment]] = ([], [])
    for phase, exps in zip(phases, (first, second), strict=True):
        for exp in exps:
            if exp.key not in seen:
                seen[exp.key] = exp
                phase.append(exp)
    return phases


def all_experiments(settings: BenchSettings) -> list[Experiment]:
    first, second = experiment_phases(settings)
    return first + second
