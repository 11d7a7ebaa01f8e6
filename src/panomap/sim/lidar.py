"""An HDL-64E-like spinning LiDAR cast with Open3D's ``RaycastingScene``.

64 beams in two blocks like the real sensor (upper block +2 deg to -8.33 deg at 1/3 deg, lower
block -8.83 deg to -24.8 deg at about 1/2 deg), 2048 azimuth steps, 0.5-80 m. Ranges get ~2 cm of
Gaussian noise, some returns drop out (more at long range, on dark surfaces and at grazing
incidence), beams reach a little into foliage, and remission follows the material's albedo and
the incidence angle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panomap.sim.geometry import LabelledMesh

# KITTI odometry seq 00's velodyne -> cam0 extrinsic, a realistic Tr for calib.txt.
TR_CAM_FROM_VELO = np.array([
    [4.276802385584e-04, -9.999672484946e-01, -8.084491683471e-03, -1.198459927713e-02],
    [-7.210626507497e-03, 8.081198471645e-03, -9.999413164504e-01, -5.403984729748e-02],
    [9.999738645903e-01, 4.859485810390e-04, -7.206933692422e-03, -2.921968648686e-01],
    [0.0, 0.0, 0.0, 1.0],
])

# Diffuse reflectivity per raw label; lane paint and sign sheeting are bright, asphalt is dark.
# Tuned towards KITTI seq 00's remission percentiles (10/50/90 %: 0.07 / 0.30 / 0.46); the
# small preset gives 0.17 / 0.29 / 0.48.
_ALBEDO = {40: 0.4, 44: 0.4, 48: 0.42, 60: 0.75, 72: 0.32, 50: 0.4, 51: 0.35, 70: 0.26,
           71: 0.22, 80: 0.45, 81: 0.95, 10: 0.35, 252: 0.35, 254: 0.3}
ALBEDO_LUT = np.full(1 << 16, 0.3, np.float32)
for _k, _v in _ALBEDO.items():
    ALBEDO_LUT[_k] = _v


def hdl64_elevations_deg() -> np.ndarray:
    upper = np.linspace(2.0, -8.33, 32)
    lower = np.linspace(-8.83, -24.8, 32)
    # Small fixed offsets: real beams are not perfectly regular (fixed, like a calibration).
    jitter = np.random.default_rng(64).normal(0.0, 0.03, 64)
    return np.r_[upper, lower] + jitter


@dataclass
class LidarModel:
    elevations_deg: np.ndarray = field(default_factory=hdl64_elevations_deg)
    azimuth_steps: int = 2048
    min_range_m: float = 0.5
    max_range_m: float = 80.0
    range_noise_m: float = 0.02
    base_dropout: float = 0.02

    def directions(self) -> np.ndarray:
        """Unit ray directions in the sensor frame, (64 * 2048, 3), laser-major like a sweep."""
        el = np.radians(self.elevations_deg)[:, None]
        az = np.pi - 2.0 * np.pi * np.arange(self.azimuth_steps)[None, :] / self.azimuth_steps
        d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                      np.sin(el) * np.ones_like(az)], axis=-1)
        return d.reshape(-1, 3)


class MeshScene:
    """A RaycastingScene over labelled meshes; a hit's ids give its label and instance."""

    def __init__(self, meshes: list[LabelledMesh]) -> None:
        import open3d as o3d

        self.scene = o3d.t.geometry.RaycastingScene()
        meshes = [m for m in meshes if m.num_faces]
        offsets = [0]
        for m in meshes:
            self.scene.add_triangles(o3d.core.Tensor(m.vertices.astype(np.float32)),
                                     o3d.core.Tensor(m.faces.astype(np.uint32)))
            offsets.append(offsets[-1] + m.num_faces)
        self.offsets = np.asarray(offsets[:-1], np.int64)
        self.vertex_groups = [m.vertices for m in meshes]
        self.empty = not meshes
        self.semantic = np.concatenate([m.semantic for m in meshes]) if meshes else None
        self.instance = np.concatenate([m.instance for m in meshes]) if meshes else None

    def cast(self, origin: np.ndarray, dirs: np.ndarray) -> dict[str, np.ndarray]:
        """Distance (inf on a miss), raw label, instance and |cos incidence| per ray."""
        import open3d as o3d

        n = len(dirs)
        if self.empty:
            return {"t": np.full(n, np.inf, np.float32), "semantic": np.zeros(n, np.uint16),
                    "instance": np.zeros(n, np.uint16), "cos": np.ones(n, np.float32)}
        rays = np.empty((n, 6), np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = dirs
        ans = self.scene.cast_rays(o3d.core.Tensor(rays))
        t = ans["t_hit"].numpy()
        hit = np.isfinite(t)
        gid = ans["geometry_ids"].numpy().astype(np.int64)
        face = np.where(hit, self.offsets[np.where(hit, gid, 0)] + ans["primitive_ids"].numpy(),
                        0)
        cos = np.abs(np.einsum("ij,ij->i", ans["primitive_normals"].numpy(), dirs))
        return {"t": t, "semantic": np.where(hit, self.semantic[face], 0).astype(np.uint16),
                "instance": np.where(hit, self.instance[face], 0).astype(np.uint16),
                "cos": cos.astype(np.float32)}


@dataclass
class ScanResult:
    points: np.ndarray  # (N, 3) float32, sensor frame, noisy
    remission: np.ndarray
    semantic: np.ndarray
    instance: np.ndarray
    static_world: np.ndarray  # (M, 3) noise-free hits on static geometry, world frame
    static_semantic: np.ndarray
    static_instance: np.ndarray


def scan(lidar: LidarModel, dirs_sensor: np.ndarray, pose: np.ndarray, static: MeshScene,
         movers: MeshScene, rng: np.random.Generator) -> ScanResult:
    """One revolution from ``pose`` (world from LiDAR): static and moving geometry, the nearer
    hit wins."""
    origin = pose[:3, 3]
    # einsum, not matmul: BLAS on a (131072, 3) x (3, 3) product is several times slower here.
    dirs = np.einsum("ij,kj->ik", dirs_sensor, pose[:3, :3]).astype(np.float32)
    st = static.cast(origin, dirs)
    mv = _cast_movers(lidar, movers, origin, dirs)
    t_all = np.minimum(mv["t"], st["t"])
    idx = np.nonzero((t_all >= lidar.min_range_m) & (t_all <= lidar.max_range_m))[0]
    use_mv = mv["t"][idx] < st["t"][idx]
    t = t_all[idx].astype(np.float64)

    def pick(key: str) -> np.ndarray:
        return np.where(use_mv, mv[key][idx], st[key][idx])

    sem, inst, cos = pick("semantic"), pick("instance"), pick("cos")
    # Foliage is porous: beams reach into crowns and hedges before they return, so vegetation
    # comes back as a fuzzy volume, not as the closed blob surface.
    leafy = sem == 70
    t[leafy] += np.minimum(rng.exponential(0.25, int(leafy.sum())), 0.6)
    albedo = ALBEDO_LUT[sem]
    # Car paint differs per car: spread its albedo by instance, reproducibly.
    is_car = (sem == 10) | (sem == 252)
    albedo = np.where(is_car, 0.05 + 0.5 * np.mod(inst * 0.6180339, 1.0), albedo)
    frac = t / lidar.max_range_m
    p_drop = lidar.base_dropout + 0.35 * frac**2 * (1.0 - albedo) + np.where(cos < 0.06, 0.5, 0.0)
    keep = rng.random(len(t)) >= p_drop
    noisy = t + rng.normal(0.0, lidar.range_noise_m, len(t))
    retro = sem == 81  # sign sheeting reflects back regardless of the angle
    shade = np.where(retro, 1.0, 0.55 + 0.45 * cos)
    # Surface texture and grime: a log-normal spread per return, as wide as in real scans.
    texture = np.exp(rng.normal(0.0, 0.3, len(t)))
    rem = albedo * shade * (1.0 - 0.3 * frac) * texture
    rem = np.clip(rem, 0.0, 0.99).astype(np.float32)
    ki = idx[keep]
    pts = (dirs_sensor[ki] * noisy[keep, None]).astype(np.float32)
    sk = keep & ~use_mv
    world = origin + dirs[idx[sk]].astype(np.float64) * t[sk, None]
    return ScanResult(pts, rem[keep], sem[keep], inst[keep], world, sem[sk], inst[sk])


def _cast_movers(lidar: LidarModel, movers: MeshScene, origin: np.ndarray, dirs: np.ndarray
                 ) -> dict[str, np.ndarray]:
    """Cast the movers only on the azimuth columns their vertices span (a few % of the rays)."""
    n = len(dirs)
    out = {"t": np.full(n, np.inf, np.float32), "semantic": np.zeros(n, np.uint16),
           "instance": np.zeros(n, np.uint16), "cos": np.ones(n, np.float32)}
    if movers.empty:
        return out
    steps = lidar.azimuth_steps
    # Azimuth columns of the rays in the world frame, read off beam 0's row of directions.
    ray_az = np.arctan2(dirs[:steps, 1], dirs[:steps, 0])
    cols = np.zeros(steps, bool)
    for v in movers.vertex_groups:
        az = np.arctan2(v[:, 1] - origin[1], v[:, 0] - origin[0])
        c = np.arctan2(np.sin(az).mean(), np.cos(az).mean())
        rel = np.angle(np.exp(1j * (az - c)))
        lo, hi = rel.min() - 0.01, rel.max() + 0.01
        d = np.angle(np.exp(1j * (ray_az - c)))
        cols |= (d >= lo) & (d <= hi)
    idx = (np.nonzero(cols)[0][None, :] + steps * np.arange(n // steps)[:, None]).reshape(-1)
    if len(idx):
        sub = movers.cast(origin, dirs[idx])
        for key in out:
            out[key][idx] = sub[key]
    return out
