"""City and run sizes of the simulator presets, chosen for the 2-core development machine.

``tiny`` feeds the unit tests (a single crossing, 10 scans), ``small`` is the demo's data (2x2
blocks, ~100 scans) and ``city`` is a 1 km x 1 km grid for scale benchmarks, streamed to disk.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from panomap.errors import ConfigError


@dataclass(frozen=True)
class Preset:
    name: str
    half_size_m: float  # the city spans [-half, half] on x and y
    block_pitch_m: float  # mean distance between parallel road centrelines
    road_phase: float  # roads sit at (k + phase) * pitch
    pitch_jitter_m: float  # roads are moved by up to this much, so blocks differ in size
    num_scans: int
    ground_cell_m: float  # largest ground triangle leg; camber and slope need a fine tessellation
    tile_m: float  # the static scene is cast tile by tile around the sensor
    parked_fill: float  # probability that a parking slot holds a car
    parked_side_prob: float  # probability that one side of a block has parking at all
    num_moving_cars: int
    num_pedestrians: int
    building_prob: float = 0.85  # probability a lot gets a building (else fence, hedge or lawn)
    car_pool: int | None = None  # parked cars reuse this many shapes (a car takes ~0.1 s to build)


PRESETS: dict[str, Preset] = {
    "tiny": Preset("tiny", half_size_m=20.0, block_pitch_m=80.0, road_phase=0.0,
                   pitch_jitter_m=0.0, num_scans=10, ground_cell_m=0.8, tile_m=64.0,
                   parked_fill=0.7, parked_side_prob=1.0, num_moving_cars=2, num_pedestrians=3),
    "small": Preset("small", half_size_m=55.0, block_pitch_m=50.0, road_phase=0.5,
                    pitch_jitter_m=3.0, num_scans=100, ground_cell_m=0.5, tile_m=128.0,
                    parked_fill=0.3, parked_side_prob=0.7, num_moving_cars=5,
                    num_pedestrians=8),
    "city": Preset("city", half_size_m=500.0, block_pitch_m=70.0, road_phase=0.0,
                   pitch_jitter_m=12.0, num_scans=3000, ground_cell_m=1.0, tile_m=64.0,
                   parked_fill=0.35, parked_side_prob=0.6, num_moving_cars=60,
                   num_pedestrians=150, car_pool=128),
}


def get_preset(name: str, num_scans: int | None = None) -> Preset:
    """The named preset, optionally with a different scan count."""
    if name not in PRESETS:
        raise ConfigError(f"simulator preset '{name}' is unknown; choose one of "
                          f"{', '.join(PRESETS)}.")
    return with_scans(PRESETS[name], num_scans)


def with_scans(preset: Preset, num_scans: int | None) -> Preset:
    """``preset`` with a different scan count (``None`` keeps its own)."""
    if num_scans is None:
        return preset
    if num_scans < 1:
        raise ConfigError(f"--scans must be at least 1, not {num_scans}.")
    return replace(preset, num_scans=int(num_scans))
