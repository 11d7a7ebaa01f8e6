"""The scene description the browser viewer draws: small JSON metadata plus flat binary arrays.

One :class:`ViewScene` holds every layer (semantic mesh, panoptic cars, trajectory, replay points,
error to the ground truth, loss curve). The server hands the arrays out by name from memory and
the offline export embeds them, so the page never reads a file path and both show the same thing.
Colours are not baked in: each vertex carries its class id and a shade factor, and the page looks
the colour up in the same palette its legend shows, so legend and mesh cannot disagree.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panomap.device import compute_threads
from panomap.instance.panoptic import face_labels
from panomap.io.labels import TRAIN_COLORS_RGB, TRAIN_NAMES

ERROR_BAR_MAX_M = 0.5  # the error layer's fixed colour bar: 0 .. 0.5 m (clipped above)
MAX_REPLAY_POINTS = 200_000
MAX_TRAJECTORY_POINTS = 20_000
_DTYPES = {"f4": np.float32, "u1": np.uint8, "u4": np.uint32}


@dataclass
class ViewScene:
    """JSON-able ``meta`` and the named arrays it refers to (float32, uint8 or uint32, flat)."""

    meta: dict = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    def add(self, name: str, values: np.ndarray, dtype: str) -> str:
        self.arrays[name] = np.ascontiguousarray(np.asarray(values).reshape(-1), _DTYPES[dtype])
        return name

    def manifest(self) -> dict:
        """``meta`` plus each array's dtype and length (what the page fetches)."""
        sizes = {n: {"dtype": _dtype_code(a), "length": int(a.size)}
                 for n, a in self.arrays.items()}
        return {**self.meta, "arrays": sizes}

    @property
    def num_faces(self) -> int:
        return int(self.meta.get("semantic", {}).get("faces", 0))


def _dtype_code(a: np.ndarray) -> str:
    return {np.dtype(v): k for k, v in _DTYPES.items()}[a.dtype]


def vertex_shade(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """A fixed light per vertex, 0..255: up-facing surfaces keep their exact class colour (255),
    walls get darker by their azimuth, so shape reads without a lighting model in the page."""
    n = np.zeros_like(vertices, dtype=np.float64)
    if len(faces):
        tri = vertices[faces]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
        for k in range(3):
            np.add.at(n, faces[:, k], fn)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    up = np.abs(n[:, 2])
    side = 0.6 * n[:, 0] + 0.8 * n[:, 1]
    shade = 0.55 + 0.45 * up + 0.15 * (1.0 - up) * side
    return np.clip(np.round(shade * 255), 0, 255).astype(np.uint8)


def add_mesh_layer(scene: ViewScene, prefix: str, vertices: np.ndarray, faces: np.ndarray,
                   vertex_class: np.ndarray, face_class: np.ndarray | None = None,
                   rgb: np.ndarray | None = None) -> dict:
    """Arrays ``<prefix>_pos/_cls/_shade/_index``; faces sorted by class so that the page draws
    one group per class and a legend toggle hides a group without rebuilding the mesh.

    ``rgb`` (V, 3) replaces the class palette: a geometry-only map (no labels, every vertex
    class 0) is coloured by height or normal in its PLY, and the page shows those colours."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    vertex_class = np.asarray(vertex_class)
    fcls = face_labels(faces, vertex_class) if face_class is None else np.asarray(face_class)
    order = np.argsort(fcls, kind="stable")
    counts = np.bincount(fcls.astype(np.int64), minlength=len(TRAIN_NAMES))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    groups = [{"class": int(c), "start": int(3 * starts[c]), "count": int(3 * counts[c])}
              for c in np.flatnonzero(counts)]
    scene.add(f"{prefix}_pos", vertices, "f4")
    scene.add(f"{prefix}_cls", vertex_class, "u1")
    scene.add(f"{prefix}_shade", vertex_shade(np.asarray(vertices, np.float64), faces), "u1")
    scene.add(f"{prefix}_index", faces[order], "u4")
    if rgb is not None:
        scene.add(f"{prefix}_rgb", rgb, "u1")
    layer = {"prefix": prefix, "vertices": int(len(vertices)), "faces": int(len(faces)),
             "groups": groups,
             "face_counts": {int(c): int(counts[c]) for c in np.flatnonzero(counts)}}
    scene.meta[prefix] = layer
    return layer


def classes_meta() -> list[dict]:
    return [{"id": i, "name": TRAIN_NAMES[i], "color": TRAIN_COLORS_RGB[i].tolist()}
            for i in range(len(TRAIN_NAMES))]


def instance_colour(iid: int) -> list[int]:
    """A distinct, saturated colour per instance id (golden-ratio hues), the same every time."""
    import colorsys

    h = (0.11 + 0.618034 * int(iid)) % 1.0
    return [int(round(255 * c)) for c in colorsys.hsv_to_rgb(h, 0.85, 0.95)]


def add_cars(scene: ViewScene, cars: list[dict]) -> None:
    """Completed car meshes and observed points, packed; each car keeps its ranges and facts.

    ``cars``: dicts with ``instance_id``, ``num_points``, ``fit_loss``, ``vertices``, ``faces`` and
    ``observed`` (M, 3) world points.
    """
    pos, shade, index, obs, meta = [], [], [], [], []
    v0 = i0 = o0 = 0
    for car in cars:
        v, f = np.asarray(car["vertices"], np.float64), np.asarray(car["faces"], np.int64)
        o = np.asarray(car["observed"], np.float32).reshape(-1, 3)
        pos.append(v)
        shade.append(vertex_shade(v, f))
        index.append(f.reshape(-1) + v0)
        obs.append(o)
        centre = v.mean(axis=0) if len(v) else o.mean(axis=0)
        fit = float(car["fit_loss"])
        meta.append({"id": int(car["instance_id"]), "points": int(car["num_points"]),
                     "fit_loss": fit if np.isfinite(fit) else None,
                     "colour": instance_colour(car["instance_id"]),
                     "centre": [float(x) for x in centre],
                     "vstart": v0, "vcount": len(v), "istart": i0, "icount": int(f.size),
                     "ostart": o0, "ocount": len(o)})
        v0, i0, o0 = v0 + len(v), i0 + int(f.size), o0 + len(o)
    scene.add("cars_pos", np.concatenate(pos) if pos else np.zeros(0), "f4")
    scene.add("cars_shade", np.concatenate(shade) if shade else np.zeros(0), "u1")
    scene.add("cars_index", np.concatenate(index) if index else np.zeros(0), "u4")
    scene.add("cars_obs", np.concatenate(obs) if obs else np.zeros(0), "f4")
    scene.meta["cars"] = meta


def add_trajectory(scene: ViewScene, positions: np.ndarray, keyframes: np.ndarray) -> None:
    """The sensor path (decimated to a few thousand vertices) and the keyframe positions."""
    positions = np.asarray(positions, np.float64).reshape(-1, 3)
    step = max(1, -(-len(positions) // MAX_TRAJECTORY_POINTS))
    path = positions[::step]
    if len(positions) and step > 1:
        path = np.vstack([path, positions[-1:]])
    scene.add("traj", path, "f4")
    scene.add("keyframes", np.asarray(keyframes, np.float64).reshape(-1, 3), "f4")
    scene.meta["trajectory"] = {"poses": int(len(positions)), "keyframes": int(len(keyframes))}


def add_replay(scene: ViewScene, xyz: np.ndarray, train_ids: np.ndarray, seed: int = 0) -> None:
    """At most MAX_REPLAY_POINTS of the replay memory (a fixed random subset), by class."""
    xyz = np.asarray(xyz).reshape(-1, 3)
    keep = np.arange(len(xyz))
    if len(xyz) > MAX_REPLAY_POINTS:
        keep = np.sort(np.random.default_rng(seed).choice(len(xyz), MAX_REPLAY_POINTS, False))
    scene.add("replay_pos", xyz[keep], "f4")
    scene.add("replay_cls", np.asarray(train_ids)[keep], "u1")
    scene.meta["replay"] = {"points": int(len(keep)), "of": int(len(xyz))}


def _lut(name: str) -> list:
    import matplotlib

    return (matplotlib.colormaps[name](np.linspace(0, 1, 256))[:, :3] * 255).round().astype(
        int).tolist()


def add_error(scene: ViewScene, vertices: np.ndarray, gt_xyz: np.ndarray | None = None,
              max_m: float = ERROR_BAR_MAX_M, distances: np.ndarray | None = None,
              reference: str = "nearest ground-truth hit point") -> dict:
    """Each semantic-mesh vertex's error on a fixed bar: ``distances`` when given (the exact
    distance to the GT mesh, protocol surface), else the distance to the nearest ``gt_xyz``."""
    from scipy.spatial import cKDTree

    if distances is None:
        tree = cKDTree(np.asarray(gt_xyz, np.float64))
        distances, _ = tree.query(vertices, k=1, workers=compute_threads())
    dist = np.asarray(distances, np.float64)
    scene.add("semantic_err", dist, "f4")
    info = {"max_m": float(max_m), "lut": _lut("viridis"), "reference": reference,
            "median_m": float(np.median(dist)) if len(dist) else 0.0,
            "p90_m": float(np.percentile(dist, 90)) if len(dist) else 0.0}
    scene.meta["error"] = info
    return info


def add_confidence(scene: ViewScene, confidence: np.ndarray) -> dict:
    """The semantic mesh's per-vertex confidence (0..1, panomap.mesh.confidence) as a colouring;
    dark is unsure."""
    conf = np.asarray(confidence, np.float64).reshape(-1)
    scene.add("semantic_conf", conf, "f4")
    info = {"lut": _lut("cividis"), "median": float(np.median(conf)) if len(conf) else 0.0,
            "share_below_half": float(np.mean(conf < 0.5)) if len(conf) else 0.0}
    scene.meta["confidence"] = info
    return info


def add_loss(scene: ViewScene, history: dict | None) -> None:
    """The loss curve (``{"iteration": [...], "total": [...], <term>: [...]}``), at most 2000
    points so that a long run's JSON stays small."""
    if not history or not history.get("iteration"):
        return
    n = len(history["iteration"])
    idx = np.unique(np.linspace(0, n - 1, min(n, 2000)).round().astype(int))
    # JSON has no NaN: a diverged step shows as a gap (None) instead of breaking the page.
    scene.meta["loss"] = {k: [_finite(history[k][i]) for i in idx] for k in history}


def _finite(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def base_meta(title: str, version: int = 1, live: bool = False) -> dict:
    return {"title": title, "version": int(version), "live": bool(live), "classes": classes_meta()}
