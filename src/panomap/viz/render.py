"""A PNG of a semantic mesh: a bird's-eye view and one oblique view, drawn with matplotlib.

matplotlib's Poly3DCollection works headless everywhere (Open3D's offscreen renderer needs EGL or
OSMesa). Big meshes are decimated with Open3D's quadric decimation first, because matplotlib
sorts and draws every triangle. Faces are shaded by a fixed light so that walls read as walls.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np


def decimate(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray, max_faces: int):
    """At most ``max_faces`` triangles (Open3D quadric decimation keeps vertex colours)."""
    if len(faces) <= max_faces:
        return vertices, faces, colors
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices),
                                  o3d.utility.Vector3iVector(faces.astype(np.int32)))
    m.vertex_colors = o3d.utility.Vector3dVector(colors.astype(np.float64) / 255.0)
    m = m.simplify_quadric_decimation(target_number_of_triangles=int(max_faces))
    return (np.asarray(m.vertices), np.asarray(m.triangles),
            np.clip(np.asarray(m.vertex_colors) * 255, 0, 255).astype(np.uint8))


def _face_colors(v: np.ndarray, f: np.ndarray, c: np.ndarray) -> np.ndarray:
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    light = np.array([0.4, 0.3, 0.87])
    shade = 0.5 + 0.5 * np.abs(n @ (light / np.linalg.norm(light)))
    base = c[f].astype(np.float64).mean(axis=1) / 255.0
    return np.clip(base * shade[:, None], 0, 1)


def _draw(ax, v, f, fc, elev: float, azim: float, title: str) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(Poly3DCollection(v[f], facecolors=fc, edgecolors="none",
                                         linewidths=0))
    # Percentile limits keep a few far-away fragments from shrinking the city to a dot.
    lo, hi = np.percentile(v, 0.5, axis=0), np.percentile(v, 99.5, axis=0)
    hi = np.maximum(hi, lo + 1e-3)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ext = hi - lo
    ax.set_box_aspect((ext[0], ext[1], max(ext[2], 0.02 * ext[:2].max())), zoom=1.25)
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()
    ax.set_title(title, fontsize=10)


def render_views(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray, out_png: Path,
                 title: str = "", max_faces: int = 60_000, dpi: int = 100) -> Path:
    """Write a bird's-eye + oblique PNG (palette-quantised to stay small); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    v, f, c = decimate(vertices, faces, colors, max_faces)
    fc = _face_colors(v, f, c)
    fig = plt.figure(figsize=(12, 6))
    _draw(fig.add_subplot(1, 2, 1, projection="3d"), v, f, fc, 90, -90, "bird's-eye")
    _draw(fig.add_subplot(1, 2, 2, projection="3d"), v, f, fc, 35, -60, "oblique")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.92, wspace=0)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    plt.close(fig)
    buf.seek(0)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    Image.open(buf).convert("RGB").quantize(colors=96).save(out_png, optimize=True)
    return out_png


def render_ply(ply_path: Path, out_png: Path, title: str = "", max_faces: int = 60_000) -> Path:
    """Render a semantic PLY written by :mod:`panomap.mesh.ply`."""
    from panomap.errors import DataError
    from panomap.mesh.ply import read_semantic_ply

    m = read_semantic_ply(ply_path)
    if len(m["faces"]) == 0:  # matplotlib would fail on the empty view limits
        raise DataError(f"{ply_path}: holds no triangles to render.")
    return render_views(m["vertices"], m["faces"], m["colors"], out_png, title, max_faces)
