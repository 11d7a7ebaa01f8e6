"""A procedural city scanned by a simulated HDL-64E, written in SemanticKITTI format with an exact
ground truth: ``simulate(preset, seed, out)``.

Everything is drawn from ``seed`` through independent streams (layout, ego route, movers, one per
scan for sensor noise), so the same seed gives the same bytes and a run can resume mid-sequence.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from panomap.errors import ConfigError, DataError
from panomap.sim.presets import PRESETS, Preset, get_preset, with_scans

__all__ = ["PRESETS", "Preset", "get_preset", "simulate"]

CHECKPOINT_NAME = "progress.npz"


def _streams(seed: int) -> dict[str, np.random.Generator]:
    names = ("layout", "ego", "movers")
    seqs = np.random.SeedSequence([int(seed), 0x5C17]).spawn(len(names))
    return {n: np.random.default_rng(s) for n, s in zip(names, seqs, strict=True)}


def _remove_extra_scans(seq_dir: Path, num_scans: int) -> None:
    """An earlier, longer run into the same folder must not leave scans without poses."""
    for sub, ext in (("velodyne", ".bin"), ("labels", ".label")):
        for f in (seq_dir / sub).glob(f"*{ext}"):
            if not f.stem.isdigit() or int(f.stem) >= num_scans:
                f.unlink()


def plan(preset: Preset, seed: int, progress: bool = False):
    """Everything but the scans: layout, ego poses and movers (cheap, deterministic)."""
    from panomap.sim.layout import build_layout
    from panomap.sim.movers import spawn_cars, spawn_pedestrians
    from panomap.sim.trajectory import ego_arc_lengths, ego_route, vehicle_poses

    rng = _streams(seed)
    layout = build_layout(preset, rng["layout"], progress=progress)
    route, start = ego_route(layout.net, preset.num_scans * 1.0 + 40.0, rng["ego"])
    s = ego_arc_lengths(route, start, preset.num_scans, rng["ego"])
    if s[-1] > route.length:
        raise ConfigError(
            f"the {preset.name} city is too small for {preset.num_scans} scans (its drive ends "
            f"after {route.length - start:.0f} m); use fewer scans or a larger preset.")
    xy, yaw = route.at(s)
    poses = vehicle_poses(layout.net, xy, yaw)
    cars = spawn_cars(layout, route, s, preset.num_moving_cars, rng["movers"])
    people = spawn_pedestrians(layout, xy, preset.num_pedestrians, rng["movers"])
    return layout, poses, cars, people


def simulate(preset: str | Preset, seed: int, out: Path, num_scans: int | None = None,
             progress: bool = False, checkpoint_every: int = 250) -> Path:
    """Simulate ``preset`` under ``seed`` into ``out``; returns ``out``.

    Writes ``out/sequences/00`` (velodyne, labels, poses.txt, calib.txt, times.txt) and
    ``out/ground_truth`` (mesh.ply, points.ply, instances.json, cars/, sim.json). An interrupted
    run resumes from ``ground_truth/progress.npz``.
    """
    from panomap.io.atomic import atomic_write_text
    from panomap.io.semantic_kitti import write_calib, write_poses, write_times
    from panomap.sim import ground_truth as gt
    from panomap.sim.city import City
    from panomap.sim.lidar import TR_CAM_FROM_VELO, LidarModel
    from panomap.sim.scanning import run_scans

    if isinstance(preset, str):
        preset = get_preset(preset, num_scans)
    else:  # a Preset object need not be one of PRESETS, so its count is checked on its own
        preset = with_scans(preset, num_scans)
    if int(seed) < 0:
        raise ConfigError(f"the simulator seed must be 0 or more, not {seed}.")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise DataError(f"{out}: exists and is not a folder, so the city cannot be written there.")
    layout, poses, cars, people = plan(preset, seed, progress)  # fails before writing anything
    seq_dir = out / "sequences" / "00"
    gt_dir = out / "ground_truth"
    seq_dir.mkdir(parents=True, exist_ok=True)
    gt_dir.mkdir(parents=True, exist_ok=True)
    _remove_extra_scans(seq_dir, preset.num_scans)
    write_calib(seq_dir, TR_CAM_FROM_VELO)
    write_poses(seq_dir, poses, TR_CAM_FROM_VELO)
    write_times(seq_dir, 0.1 * np.arange(len(poses)))

    city = City(layout, preset.ground_cell_m)
    lidar = LidarModel()
    stats = run_scans(city, lidar, poses, cars, people, seq_dir, gt_dir / CHECKPOINT_NAME,
                      seed=seed, tag=f"{preset.name}:{seed}:{len(poses)}", progress=progress,
                      checkpoint_every=checkpoint_every)
    tiles = (m for _, m in city.iter_tiles())
    if progress:
        from tqdm import tqdm

        tiles = tqdm(tiles, total=city.num_tiles**2, desc="ground-truth mesh", unit="tile")
    gt.write_mesh_ply(gt_dir / "mesh.ply", tiles)
    gt.write_instances(gt_dir, layout.parked)
    meta = {"preset": preset.name, "seed": int(seed), "num_scans": len(poses),
            "half_size_m": preset.half_size_m, "num_parked_cars": len(layout.parked),
            "num_moving_cars": len(cars), "num_pedestrians": len(people),
            **stats}
    atomic_write_text(gt_dir / "sim.json", json.dumps(meta, indent=1, sort_keys=True) + "\n")
    (gt_dir / CHECKPOINT_NAME).unlink(missing_ok=True)
    return out
