"""Per-instance baselines the paper compares the prior against (its Fig. 7, by eye; here measured).

- Poisson surface reconstruction and ball pivoting, both from Open3D, on the car's points with
  normals estimated from neighbours and oriented towards the sensor that saw each point;
- SIREN fitted to the car alone (sine MLP, SDF = 0 and normal constraints on the points, eikonal
  term, and the exp(-alpha |f|) off-surface penalty of the SIREN paper), meshed by marching cubes.
All return a world-frame trimesh, or None when the method produced nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from panomap.instance.box import CarBox
from panomap.mesh.unit_cube import mesh_unit_cube


def oriented_cloud(points: np.ndarray, origins: np.ndarray, voxel_m: float = 0.03):
    """An Open3D cloud (voxel-downsampled) with normals pointing towards the sensor."""
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.normals = o3d.utility.Vector3dVector(origins - points)  # carried through the average
    pcd = pcd.voxel_down_sample(voxel_m)
    towards = np.asarray(pcd.normals).copy()
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=20))
    n = np.asarray(pcd.normals)
    flip = np.sum(n * towards, axis=1) < 0
    n[flip] *= -1
    pcd.normals = o3d.utility.Vector3dVector(n)
    return pcd


def _to_trimesh(o3d_mesh):
    import trimesh

    v, f = np.asarray(o3d_mesh.vertices), np.asarray(o3d_mesh.triangles)
    return trimesh.Trimesh(v, f, process=True) if len(f) else None


def poisson_mesh(points, origins, box: CarBox, depth: int = 8, density_quantile: float = 0.05):
    """Screened Poisson; low-density (extrapolated) vertices and anything outside the box go.

    One thread: PoissonRecon's threaded path segfaults now and then (Open3D issue #6828; it
    killed a whole test suite here under load), and with one thread its mesh also repeats.
    """
    import open3d as o3d

    pcd = oriented_cloud(points, origins)
    mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
        pcd, depth=depth, n_threads=1)
    dens = np.asarray(dens)
    drop = dens < np.quantile(dens, density_quantile)
    drop |= ~box.contains(np.asarray(mesh.vertices), 0.3)
    mesh.remove_vertices_by_mask(drop)
    return _to_trimesh(mesh)


def ball_pivoting_mesh(points, origins):
    """Ball pivoting with radii of 1, 2 and 4 times the mean point spacing."""
    import open3d as o3d

    pcd = oriented_cloud(points, origins)
    spacing = float(np.mean(pcd.compute_nearest_neighbor_distance()))
    radii = o3d.utility.DoubleVector([spacing, 2 * spacing, 4 * spacing])
    mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(pcd, radii)
    return _to_trimesh(mesh)


class Siren(nn.Module):
    """SIREN: sine activations with the paper's initialisation (w0 = 30 on the first layer)."""

    def __init__(self, hidden: int = 128, layers: int = 3, w0: float = 30.0) -> None:
        super().__init__()
        dims = [3] + [hidden] * layers
        self.linears = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:],
                                                                      strict=True))
        self.out = nn.Linear(hidden, 1)
        self.w0 = w0
        with torch.no_grad():
            self.linears[0].weight.uniform_(-1 / 3, 1 / 3)
            for lin in [*self.linears[1:], self.out]:
                bound = np.sqrt(6 / lin.in_features) / w0
                lin.weight.uniform_(-bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for lin in self.linears:
            x = torch.sin(self.w0 * lin(x))
        return self.out(x).squeeze(-1)


@dataclass(frozen=True)
class SirenSettings:
    steps: int = 500
    batch: int = 1024
    lr: float = 1e-4
    hidden: int = 64
    layers: int = 3
    resolution: int = 64
    seed: int = 0


def _siren_loss(model, surf, normals, off):
    x = torch.cat([surf, off]).requires_grad_(True)
    f = model(x)
    (grad,) = torch.autograd.grad(f.sum(), x, create_graph=True)
    n = len(surf)
    on = f[:n].abs().mean() * 3e3
    normal = (1 - torch.cosine_similarity(grad[:n], normals, dim=-1)).mean() * 1e2
    eik = (grad.norm(dim=-1) - 1).abs().mean() * 5e1
    offs = torch.exp(-100 * f[n:].abs()).mean() * 1e2
    return on + normal + eik + offs


def siren_mesh(points, origins, box: CarBox, cfg: SirenSettings = SirenSettings()):
    """Fit a SIREN to one car in its unit cube and mesh its zero level set."""
    pcd = oriented_cloud(points, origins, voxel_m=0.02)
    surf = torch.as_tensor(box.to_unit(np.asarray(pcd.points)), dtype=torch.float32)
    rot = box.rotation()
    normals = torch.as_tensor(np.asarray(pcd.normals) @ rot, dtype=torch.float32)
    torch.manual_seed(cfg.seed)
    model = Siren(cfg.hidden, cfg.layers)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    gen = torch.Generator().manual_seed(cfg.seed)
    for _ in range(cfg.steps):
        idx = torch.randint(len(surf), (min(cfg.batch, len(surf)),), generator=gen)
        off = torch.rand(len(idx), 3, generator=gen) - 0.5
        loss = _siren_loss(model, surf[idx], normals[idx], off)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    model.eval()
    mesh = mesh_unit_cube(model, cfg.resolution)
    if mesh is None:
        return None
    mesh.vertices = box.from_unit(mesh.vertices)
    # Like Poisson's, the surface is cropped to the box: what lies outside is not the car.
    inside = box.contains(mesh.triangles_center, 0.3)
    return mesh.submesh([np.flatnonzero(inside)], append=True) if inside.any() else None
