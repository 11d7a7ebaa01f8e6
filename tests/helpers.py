"""What several test modules share, imported as ``from helpers import ...`` (pytest puts this
folder on the path): a ray-cast street (in memory or written as SemanticKITTI) and its held-out
surface; ``cli`` (a command in this process); and the short-training configs: ``QUICK`` (3
scans, for a config file or the CLI), ``small_config`` (a Fourier model on the street) and
``tiled_config`` (two tiles of the tiny city)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np

from panomap.cli import main
from panomap.config import Config, dump_config, load_config, with_overrides
from panomap.io.base import Scan

ROAD, BUILDING, CAR, MOVING_CAR, OUTLIER = 40, 50, 10, 252, 1
WALL_X = 12.0


def street_meshes():
    """(mesh, raw id) pairs: a 60x30 m ground, a wall at x = WALL_X, a 4x2x1.5 m box."""
    import open3d as o3d

    ground = o3d.geometry.TriangleMesh.create_box(60.0, 30.0, 0.2).translate((-30, -15, -0.2))
    wall = o3d.geometry.TriangleMesh.create_box(0.5, 30.0, 6.0).translate((WALL_X, -15, 0))
    car = o3d.geometry.TriangleMesh.create_box(4.0, 2.0, 1.5).translate((2.0, 3.0, 0.0))
    return [(ground, ROAD), (wall, BUILDING), (car, CAR)]


def raycast_scan(position: np.ndarray, beams: int = 24, azimuths: int = 360) -> tuple:
    """Hits of a spinning LiDAR at ``position``: (points in sensor frame, raw labels)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    labels = [scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(m)) for m, _ in
              street_meshes()]
    raw_of = {gid: raw for gid, (_, raw) in zip(labels, street_meshes(), strict=True)}
    el = np.deg2rad(np.linspace(-25.0, 5.0, beams))
    az = np.deg2rad(np.arange(azimuths) * 360.0 / azimuths)
    e, a = np.meshgrid(el, az)
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    rays = np.hstack([np.tile(position, (len(d), 1)), d]).astype(np.float32)
    ans = scene.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy()
    ok = np.isfinite(t) & (t < 60.0)
    pts = d[ok] * t[ok, None]
    gid = ans["geometry_ids"].numpy()[ok]
    raw = np.array([raw_of[int(g)] for g in gid], dtype=np.uint16)
    return pts.astype(np.float32), raw


class StreetDataset:
    """An in-memory :class:`panomap.io.base.Dataset` of ray-cast scans along the x axis."""

    name: ClassVar[str] = "street"

    def __init__(self, num_scans: int = 6, step_m: float = 1.0, labelled: bool = True,
                 beams: int = 24, azimuths: int = 360):
        self.positions = [np.array([-6.0 + i * step_m, 0.0, 1.7]) for i in range(num_scans)]
        self.labelled, self.beams, self.azimuths = labelled, beams, azimuths

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def poses(self) -> np.ndarray:
        out = np.tile(np.eye(4), (len(self), 1, 1))
        out[:, :3, 3] = np.array(self.positions)
        return out

    @property
    def root(self) -> Path:
        return Path("/nonexistent/street")

    def num_labelled(self) -> int:
        return len(self) if self.labelled else 0

    def __getitem__(self, index: int) -> Scan:
        pts, raw = raycast_scan(self.positions[index], self.beams, self.azimuths)
        return Scan(index=index, points=pts, remission=np.zeros(len(pts), np.float32),
                    pose=self.poses[index], semantic=raw if self.labelled else None)


def surface_truth(n: int = 2000, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Held-out surface points seen by the sensors: ground near the road, the wall's face."""
    rng = np.random.default_rng(seed)
    g = np.c_[rng.uniform(-8, 8, n), rng.uniform(-6, 6, n), np.zeros(n)]
    w = np.c_[np.full(n, WALL_X), rng.uniform(-5, 5, n), rng.uniform(0.3, 3.0, n)]
    return np.vstack([g, w]), np.r_[np.full(n, 9), np.full(n, 13)].astype(np.uint8)


def write_street(root: Path, num_scans: int = 6, beams: int = 16, azimuths: int = 180) -> Path:
    """Write the ray-cast street as a SemanticKITTI sequence ``root/sequences/00``."""
    from panomap.io.semantic_kitti import write_calib, write_poses, write_scan, write_times

    ds = StreetDataset(num_scans=num_scans, beams=beams, azimuths=azimuths)
    seq = root / "sequences" / "00"
    for i in range(num_scans):
        scan = ds[i]
        write_scan(seq, i, scan.points, scan.remission, scan.semantic,
                   np.zeros(len(scan), np.uint16))
    write_poses(seq, ds.poses, np.eye(4))
    write_calib(seq, np.eye(4))
    write_times(seq, np.arange(num_scans) * 0.1)
    return root


def small_config(iterations: int = 40, final: int = 100) -> Config:
    """A small Fourier model (cpu_fourier.yaml's losses) on the street."""
    cfg = load_config("cpu_fourier")
    cfg.data.min_range_m = 0.5
    cfg.scene.bounds_min_m, cfg.scene.bounds_max_m = (-30.0, -20.0, -5.0), (30.0, 20.0, 15.0)
    m = cfg.model
    m.hidden_dim, m.num_hidden_layers, m.num_frequencies, m.fourier_sigma = 64, 3, 32, 4.0
    m.semantic_hidden_dim, m.semantic_num_hidden_layers = 32, 2
    s = cfg.sampling
    s.keyframe_every, s.surface_points_per_iter, s.instance_points_per_iter = 1, 1024, 64
    cfg.loss.eikonal_points_per_iter = 256
    cfg.loss.eikonal_weight, cfg.loss.normal_weight = 1.0, 1.0
    t = cfg.train
    t.iterations_per_keyframe, t.final_iterations, t.learning_rate = iterations, final, 2e-3
    t.device, t.num_threads, t.checkpoint_every_keyframes = "cpu", 1, 1
    return cfg


# A few steps of a small model on 3 scans: the short training for a config file or the CLI.
QUICK = {
    "data": {"max_scans": 3},
    "model": {"num_frequencies": 16, "hidden_dim": 32, "num_hidden_layers": 2,
              "semantic_hidden_dim": 16, "semantic_num_hidden_layers": 1},
    "sampling": {"keyframe_every": 2, "surface_points_per_iter": 1024,
                 "instance_points_per_iter": 64, "off_surface_points_per_iter": 1024},
    "loss": {"eikonal_points_per_iter": 256},
    "train": {"iterations_per_keyframe": 3, "final_iterations": 2, "device": "cpu",
              "num_threads": 1, "seed": 3},
}


# The tiled-map tests' short training: they check tiling, not the scene model's accuracy.
TILED = {
    "model": {"num_frequencies": 32, "hidden_dim": 64, "num_hidden_layers": 3,
              "semantic_hidden_dim": 64, "semantic_num_hidden_layers": 2},
    "sampling": {"surface_points_per_iter": 2048, "instance_points_per_iter": 256,
                 "off_surface_points_per_iter": 2048},
    "loss": {"eikonal_points_per_iter": 512},
    "train": {"iterations_per_keyframe": 3, "final_iterations": 60, "device": "cpu",
              "num_threads": 1, "checkpoint_every_keyframes": 1},
    "mesh": {"resolution_m": 0.4},
    "eval": {"num_sample_points": 100_000, "miou_max_points": 50_000},
    # The tiny city spans x, y in [-20, 20]: 40 m tiles from (0, -20) split it at x = 0.
    "tiles": {"origin_m": (0.0, -20.0)},
}
BORDER_TILES = ("x-1_y0", "x0_y0")


def mapped_street(tmp: Path, mesh: bool = True) -> tuple[Path, Path]:
    """(data, run) in ``tmp``: a tiny street (2 scans) mapped by ``panomap map`` in a process of
    its own with 2 + 2 iterations and, with ``mesh``, meshed at 0.5 m."""
    data = write_street(tmp / "data", num_scans=2, beams=8, azimuths=90)
    cfg = small_config(iterations=2, final=2)
    if mesh:
        cfg.mesh.resolution_m = 0.5
    dump_config(cfg, tmp / "street.yaml")
    run = tmp / "run"
    commands = [["map", str(data), "--config", str(tmp / "street.yaml"), "--out", str(run)]]
    for argv in commands + ([["mesh", str(run)]] if mesh else []):
        res = subprocess.run([sys.executable, "-m", "panomap.cli", *argv, "-q"],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
    return data, run


def cli(*args: str) -> None:
    """``panomap ARGS`` in this process; typer ends a successful command with SystemExit(0)."""
    try:
        main([str(a) for a in args])
    except SystemExit as done:
        assert done.code == 0, f"panomap {' '.join(map(str, args))} exited {done.code}"


def tiled_config(path: Path, **sections) -> Path:
    """``TILED`` (and ``sections``) over the defaults, written to ``path``."""
    cfg = with_overrides(load_config("cpu"), "test", **TILED)
    if sections:
        cfg = with_overrides(cfg, "test", **sections)
    dump_config(cfg, path)
    return path


def rigid(rotvec, t) -> np.ndarray:
    """The 4x4 pose of rotation vector ``rotvec`` (rad) and translation ``t`` (m)."""
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    m[:3, 3] = t
    return m
