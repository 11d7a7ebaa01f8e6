"""PNGs of meshes: a bird's-eye view with a scale bar and an oblique view, with a class legend.

matplotlib works headless everywhere (Open3D's offscreen renderer needs EGL or OSMesa). The
bird's-eye view is a 2-D PolyCollection drawn lowest faces first, so roofs cover the ground, and
shaded by height; the oblique view is a shaded Poly3DCollection. Big meshes are decimated with
Open3D's quadric decimation first, because matplotlib draws every triangle. The same helpers draw
the simulator's preview (panomap.viz.preview).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from panomap.io.atomic import atomic_write
from panomap.mesh.decimate import decimate

Legend = list[tuple[str, np.ndarray]]  # (label, RGB uint8)


def _lit(v: np.ndarray, f: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Face colours (0..1) shaded by a fixed light, so that walls read as walls."""
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    light = np.array([0.4, 0.3, 0.87])
    shade = 0.5 + 0.5 * np.abs(n @ (light / np.linalg.norm(light)))
    base = c[f].astype(np.float64).mean(axis=1) / 255.0
    return np.clip(base * shade[:, None], 0, 1)


def _limits(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Percentile limits keep a few far-away fragments from shrinking the city to a dot.
    lo, hi = np.percentile(v, 0.5, axis=0), np.percentile(v, 99.5, axis=0)
    return lo, np.maximum(hi, lo + 1e-3)


def draw_birdseye(ax, tri: np.ndarray, face_rgb: np.ndarray, lo: np.ndarray,
                  hi: np.ndarray) -> None:
    """Triangles (F, 3, 3) from above, lowest first, lighter with height; equal aspect."""
    from matplotlib.collections import PolyCollection

    z = tri[:, :, 2].mean(axis=1)
    order = np.argsort(z, kind="stable")
    tri, rgb, z = tri[order], face_rgb[order], z[order]
    shade = np.clip(0.75 + 0.25 * (z - np.percentile(z, 5)) / 25.0, 0.6, 1.0)[:, None]
    ax.add_collection(PolyCollection(tri[:, :, :2], facecolors=np.clip(rgb * shade, 0, 1),
                                     edgecolors="none", antialiaseds=False, rasterized=True))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")


def scale_bar(ax, extent_m: float) -> None:
    """A bar of a round length (about a fifth of the view) in the lower right corner."""
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    target = extent_m / 5
    length = max(x for x in (1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000)
                 if x <= max(target, 1))
    ax.add_artist(AnchoredSizeBar(ax.transData, length, f"{length} m", "lower right",
                                  pad=0.4, sep=4, frameon=True, size_vertical=extent_m / 150))


def add_legend(fig_or_ax, entries: Legend, **kwargs) -> None:
    from matplotlib.patches import Patch

    handles = [Patch(color=np.asarray(rgb) / 255.0, label=name) for name, rgb in entries]
    fig_or_ax.legend(handles=handles, fontsize=8, frameon=False, **kwargs)


def _oblique(ax, v: np.ndarray, f: np.ndarray, fc: np.ndarray, lo, hi) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(Poly3DCollection(v[f], facecolors=fc, edgecolors="none", linewidths=0))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ext = hi - lo
    ax.set_box_aspect((ext[0], ext[1], max(ext[2], 0.02 * ext[:2].max())), zoom=1.25)
    ax.view_init(elev=35, azim=-60)
    ax.set_axis_off()


def save_png(fig, out_png: Path, dpi: int, colors: int = 96) -> Path:
    """Save a figure as a palette-quantised PNG (small enough for a README)."""
    import matplotlib.pyplot as plt
    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    plt.close(fig)
    buf.seek(0)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    image = Image.open(buf).convert("RGB").quantize(colors=colors)
    atomic_write(out_png, lambda tmp: image.save(tmp, format="PNG", optimize=True))
    return out_png


def render_views(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray, out_png: Path,
                 title: str = "", legend: Legend | None = None, max_faces: int = 60_000,
                 dpi: int = 100) -> Path:
    """Write a bird's-eye (with a scale bar) + oblique PNG with a legend; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v, f, c = decimate(vertices, faces, colors, max_faces)
    fc = _lit(v, f, c)
    lo, hi = _limits(v)
    fig = plt.figure(figsize=(13, 6))
    top = fig.add_subplot(1, 2, 1)
    draw_birdseye(top, v[f], c[f].astype(np.float64).mean(axis=1) / 255.0, lo, hi)
    top.set_axis_off()
    top.set_title("bird's-eye", fontsize=10)
    scale_bar(top, float(max(hi[:2] - lo[:2])))
    side = fig.add_subplot(1, 2, 2, projection="3d")
    _oblique(side, v, f, fc, lo, hi)
    side.set_title("oblique", fontsize=10)
    if legend:
        add_legend(fig, legend, loc="center right", ncol=1)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0.01, right=0.86 if legend else 0.99, bottom=0.02, top=0.9,
                        wspace=0.02)
    return save_png(fig, out_png, dpi)


def class_legend(train_ids: np.ndarray) -> Legend:
    """One entry per training class present, in id order (the SemanticKITTI colours)."""
    from panomap.io.labels import TRAIN_NAMES, train_colors

    present = [int(t) for t in np.unique(train_ids) if t != 0]
    return [(TRAIN_NAMES[t], train_colors(np.array([t]))[0]) for t in present]


def mesh_title(semantic: np.ndarray, name: str) -> str:
    """ "semantic mesh: NAME", or "geometry mesh: NAME" when no vertex has a class (a map made
    from unlabelled scans, coloured by height or normal)."""
    return f"{'semantic' if np.any(semantic) else 'geometry'} mesh: {name}"


def render_ply(ply_path: Path, out_png: Path, title: str = "", max_faces: int = 60_000,
               name: str = "") -> Path:
    """Render a scene mesh (:func:`panomap.mesh.ply.write_semantic_ply`) with its class legend.
    Without a ``title``, one naming ``name``: "semantic mesh", or "geometry mesh" for a mesh
    whose map had no labels (every vertex class 0; it is coloured by height or normal)."""
    from panomap.errors import DataError
    from panomap.mesh.ply import read_semantic_ply

    m = read_semantic_ply(ply_path)
    if len(m["faces"]) == 0:  # matplotlib would fail on the empty view limits
        raise DataError(f"{ply_path}: holds no triangles to render.")
    labelled = bool(np.any(m["semantic"]))
    if not title and name:
        title = mesh_title(m["semantic"], name)
    return render_views(m["vertices"], m["faces"], m["colors"], out_png, title,
                        class_legend(m["semantic"]) if labelled else None, max_faces)


def render_panoptic(ply_path: Path, out_png: Path, title: str = "",
                    max_faces: int = 60_000) -> Path:
    """Render ``mesh/panoptic.ply``: the scene by class, each completed car in its own colour."""
    from panomap.errors import DataError
    from panomap.instance.panoptic import read_panoptic_ply
    from panomap.io.labels import train_colors

    pan = read_panoptic_ply(ply_path)
    if len(pan.faces) == 0:
        raise DataError(f"{ply_path}: holds no triangles to render.")
    face_rgb = train_colors(pan.face_semantic)
    cars = pan.face_instance > 0
    ids = np.unique(pan.face_instance[cars])
    palette = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200],
                        [245, 130, 48], [145, 30, 180], [70, 240, 240], [240, 50, 230]], np.uint8)
    face_rgb[cars] = palette[np.searchsorted(ids, pan.face_instance[cars]) % len(palette)]
    # Each car is its own mesh in the file, so colouring its vertices by face is exact.
    vertex_rgb = np.zeros((len(pan.vertices), 3), np.uint8)
    vertex_rgb[pan.faces.reshape(-1)] = np.repeat(face_rgb, 3, axis=0)
    legend = class_legend(pan.face_semantic[~cars])
    legend.append((f"completed cars ({len(ids)})", palette[0]))
    return render_views(pan.vertices, pan.faces, vertex_rgb, out_png, title, legend, max_faces)
