"""A bird's-eye PNG of a simulated city: the ground-truth mesh coloured by class, the ego
trajectory on top, a legend and a scale bar; drawn by panomap.viz.render's bird's-eye view.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.io.atomic import atomic_write


def read_labelled_mesh(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (V, 3), faces (F, 3) and per-face raw labels of a ground-truth ``mesh.ply``."""
    from panomap.mesh.ply import SEMANTIC_RAW, read_mesh, semantic_of

    if not path.is_file():
        raise DataError(f"{path}: the ground-truth mesh is missing; run `panomap simulate` first.")
    v, faces, _, f = read_mesh(path, "ground-truth mesh")
    return v, faces, semantic_of(f, SEMANTIC_RAW, path, "face")


def write_preview(out: Path, png: Path | None = None, dpi: int = 110, margin_m: float = 60.0
                  ) -> Path:
    """Render ``out``'s ground truth and trajectory to ``png`` (default ``out/preview.png``),
    cropped to ``margin_m`` around the trajectory (a 1 km city is mostly never visited)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from panomap.io.labels import raw_colors, raw_name
    from panomap.io.semantic_kitti import SemanticKittiSequence
    from panomap.viz.render import draw_birdseye, scale_bar

    out = Path(out)
    png = Path(png) if png else out / "preview.png"
    v, f, sem = read_labelled_mesh(out / "ground_truth" / "mesh.ply")
    poses = SemanticKittiSequence(out).poses
    lo = poses[:, :2, 3].min(0) - margin_m
    hi = poses[:, :2, 3].max(0) + margin_m
    centre = v[f].mean(1)[:, :2]
    inside = np.all((centre >= lo) & (centre <= hi), axis=1)
    f, sem = f[inside], sem[inside]
    tri = v[f]
    normal_z = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(normal_z, axis=1)
    up = np.abs(normal_z[:, 2]) > 0.2 * np.maximum(area, 1e-12)  # walls vanish from above
    tri, sem = tri[up], sem[up]

    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    lo, hi = np.maximum(lo, v[:, :2].min(0)), np.minimum(hi, v[:, :2].max(0))
    draw_birdseye(ax, tri, raw_colors(sem) / 255.0, lo, hi)
    ax.plot(poses[:, 0, 3], poses[:, 1, 3], color="white", lw=3.0)
    ax.plot(poses[:, 0, 3], poses[:, 1, 3], color="black", lw=1.2, label="ego trajectory")
    ax.plot(*poses[0, :2, 3], "o", color="black", ms=6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    scale_bar(ax, float(max(hi - lo)))
    handles = [Patch(color=raw_colors(np.array([c]))[0] / 255.0, label=raw_name(c))
               for c in np.unique(sem).tolist()]
    ax.legend(handles=[*handles, ax.lines[1]], loc="upper left", bbox_to_anchor=(1.01, 1.0),
              fontsize=8, frameon=False)
    ax.set_title(f"{out.name}: ground truth and trajectory ({len(poses)} scans)")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(png, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    plt.close(fig)
    return png
