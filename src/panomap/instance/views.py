"""Simulated LiDAR views of one car, for completion benchmarks and tests.

A sensor drives past the car on a straight track parallel to it, on one side, and casts the
HDL-64E's 64 beams (:func:`panomap.sim.lidar.hdl64_elevations_deg`) over the azimuths the car
spans, with Open3D's ``RaycastingScene``. A long track sees one side and parts of both ends; a
single scan abeam sees one side only, the hardest partial view. Ranges get Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.instance.box import CarBox


@dataclass(frozen=True)
class ViewSettings:
    lateral_m: float = 5.0  # sensor track to the car's centre line, on the car's right (-y)
    sensor_height_m: float = 1.73
    track_m: float = 16.0  # length of the drive past, centred on the car; 0: one scan abeam
    num_scans: int = 5
    azimuth_step_deg: float = 0.18
    range_noise_m: float = 0.02
    seed: int = 0


@dataclass
class CarView:
    points: np.ndarray  # (N, 3) world hits
    origins: np.ndarray  # (N, 3) world sensor position of each hit
    box: CarBox  # the true box of the car


def place(mesh, yaw: float, xy: tuple[float, float] = (0.0, 0.0)):
    """A copy of a canonical car mesh turned by ``yaw`` and moved to ``xy`` on the ground."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.array([[c, -s, 0, xy[0]], [s, c, 0, xy[1]], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    return mesh.copy().apply_transform(T)


def true_box(mesh, yaw: float, xy: tuple[float, float] = (0.0, 0.0)) -> CarBox:
    """The box of a canonical car mesh placed by :func:`place`."""
    lo, hi = mesh.bounds
    centre_local = (lo + hi) / 2.0
    c, s = np.cos(yaw), np.sin(yaw)
    centre = np.array([c * centre_local[0] - s * centre_local[1] + xy[0],
                       s * centre_local[0] + c * centre_local[1] + xy[1], centre_local[2]])
    return CarBox(centre, hi - lo, float(yaw))


def drive_by(mesh, cfg: ViewSettings = ViewSettings(), yaw: float = 0.0,
             xy: tuple[float, float] = (0.0, 0.0)) -> CarView:
    """The points a sensor driving past the (canonical) car ``mesh`` placed at yaw/xy gets."""
    import open3d as o3d

    from panomap.sim.lidar import hdl64_elevations_deg

    rng = np.random.default_rng(cfg.seed)
    world = place(mesh, yaw, xy)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(world.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(world.faces, np.uint32)))
    c, s = np.cos(yaw), np.sin(yaw)
    fwd, left = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    along = np.linspace(-cfg.track_m / 2, cfg.track_m / 2, cfg.num_scans) if cfg.track_m > 0 \
        else np.zeros(1)
    el = np.radians(hdl64_elevations_deg())[:, None]
    pts, origins = [], []
    for a in along:
        o = np.array([xy[0], xy[1], cfg.sensor_height_m]) + a * fwd - cfg.lateral_m * left
        rel = np.asarray(world.vertices) - o
        az_c = np.arctan2(rel[:, 1].mean(), rel[:, 0].mean())
        span = np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - az_c)))
        az = az_c + np.arange(span.min() - 0.02, span.max() + 0.02,
                              np.radians(cfg.azimuth_step_deg))[None, :]
        dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                         np.sin(el) * np.ones_like(az)], axis=-1).reshape(-1, 3)
        rays = np.concatenate([np.broadcast_to(o, dirs.shape), dirs], axis=1).astype(np.float32)
        t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
        hit = np.isfinite(t)
        r = t[hit] + rng.normal(0.0, cfg.range_noise_m, int(hit.sum()))
        pts.append(o + dirs[hit] * r[:, None])
        origins.append(np.broadcast_to(o, (int(hit.sum()), 3)))
    return CarView(np.concatenate(pts), np.concatenate(origins), true_box(mesh, yaw, xy))


def perturb_box(box: CarBox, yaw_err_rad: float = 0.0, shift_m: float = 0.0,
                size_err: float = 0.0, seed: int = 0) -> CarBox:
    """``box`` with a yaw error, its centre moved ``shift_m`` in a random horizontal direction,
    and its size scaled by ``1 + size_err`` (a detector's typical mistakes)."""
    angle = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi)
    shift = shift_m * np.array([np.cos(angle), np.sin(angle), 0.0])
    return CarBox(box.center + shift, box.size * (1.0 + size_err), box.yaw + yaw_err_rad)
