"""Fewer triangles for a picture or a web page: Open3D's quadric decimation."""

from __future__ import annotations

import numpy as np


def decimate(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray | None,
             max_faces: int):
    """At most ``max_faces`` triangles (Open3D quadric decimation keeps vertex colours)."""
    if len(faces) <= max_faces:
        return vertices, faces, colors
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(vertices, np.float64)),
                                  o3d.utility.Vector3iVector(faces.astype(np.int32)))
    if colors is not None:
        m.vertex_colors = o3d.utility.Vector3dVector(colors.astype(np.float64) / 255.0)
    m = m.simplify_quadric_decimation(target_number_of_triangles=int(max_faces))
    out_colors = None
    if colors is not None:
        out_colors = np.clip(np.asarray(m.vertex_colors) * 255, 0, 255).astype(np.uint8)
    return np.asarray(m.vertices), np.asarray(m.triangles), out_colors
