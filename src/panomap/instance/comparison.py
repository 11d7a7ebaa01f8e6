"""A side-by-side picture of one car: its points, the true mesh and each method's mesh.

Drawn with matplotlib's shaded 3-D polygons (meshes decimated with Open3D's quadric decimation
for speed), all panels from the same oblique view in the car's box frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.instance.box import CarBox
from panomap.io.atomic import atomic_write
from panomap.mesh.decimate import decimate


def _triangles(mesh, box: CarBox, max_faces: int) -> np.ndarray:
    v, f, _ = decimate(box.to_box(mesh.vertices), np.asarray(mesh.faces), None, max_faces)
    return v[f]


def _panel(ax, title: str, box: CarBox, mesh=None, points=None, max_faces: int = 3000) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if mesh is not None and len(mesh.faces):
        ax.add_collection3d(Poly3DCollection(_triangles(mesh, box, max_faces), shade=True,
                                             facecolors="lightsteelblue"))
    if points is not None:
        p = box.to_box(points)
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.5, c="k")
    half = box.size.max() / 2 + 0.3
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_zlim(-half / 2, half / 2)
    ax.set_box_aspect((1.0, 1.0, 0.5))
    ax.view_init(elev=25, azim=-60)
    ax.set_title(title, fontsize=9)
    ax.set_axis_off()


def render_comparison(out_png: Path, box: CarBox, points: np.ndarray, truth,
                      meshes: dict[str, object], scores: dict[str, dict | None]) -> Path:
    """Points, the true mesh, then one panel per method titled with its CD-L1."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = 2 + len(meshes)
    fig = plt.figure(figsize=(2.6 * n, 2.2))
    _panel(fig.add_subplot(1, n, 1, projection="3d"), f"{len(points)} points", box,
           points=points[:: max(1, len(points) // 5000)])
    _panel(fig.add_subplot(1, n, 2, projection="3d"), "true mesh", box, mesh=truth)
    for i, (name, mesh) in enumerate(meshes.items()):
        s = scores.get(name)
        title = f"{name}: CD-L1 {s['chamfer_l1_m']:.3f} m" if s else f"{name}: no mesh"
        _panel(fig.add_subplot(1, n, 3 + i, projection="3d"), title, box, mesh=mesh)
    fig.tight_layout()
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out_png, lambda tmp: fig.savefig(tmp, dpi=90, format="png"))
    plt.close(fig)
    return out_png
