"""panomap's one PLY layer: binary little-endian meshes and point sets that Open3D, MeshLab and
trimesh open, with named per-vertex and per-face properties.

The class id's property is named by its id space, so a file never leaves a reader guessing:

- ``semantic_train``: a training id 0..19 (0 = unlabelled; see panomap.io.labels), in the scene
  meshes ``RUN/mesh/scene.ply`` and ``RUN/mesh/panoptic.ply`` (uchar, per vertex; per face too
  in the panoptic mesh, next to ``instance``);
- ``semantic_raw``: a raw SemanticKITTI id (10 = car, 40 = road, ...), in the simulator's ground
  truth ``ground_truth/mesh.ply`` (per face) and ``ground_truth/points.ply`` (per vertex).

Colours are ``red green blue`` (uchar, the SemanticKITTI palette). Files written before the
properties were named carry a plain ``semantic``; the readers still take it. Open3D's tensor
reader does not keep custom properties: read them with plyfile (these functions) or trimesh.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.io.atomic import atomic_write
from panomap.io.labels import NUM_TRAIN_CLASSES

SEMANTIC_TRAIN = "semantic_train"
SEMANTIC_RAW = "semantic_raw"
LEGACY_SEMANTIC = "semantic"
CONFIDENCE = "confidence"  # per-vertex float in [0, 1], panomap.mesh.confidence
# A triangle in the packed binary layout: the list count, then three vertex indices.
FACE_INDICES = [("n", "u1"), ("v", "<i4", (3,))]


def _header(elements: list[tuple[str, np.dtype, int]]) -> str:
    """The PLY header of ``elements`` (name, packed dtype, count); a face element's ``n``/``v``
    pair is declared as the list property ``vertex_indices``."""
    lines = ["ply", "format binary_little_endian 1.0"]
    for name, dtype, count in elements:
        lines.append(f"element {name} {count}")
        for field in dtype.names:
            if field == "n":
                continue
            if field == "v":
                lines.append("property list uchar int vertex_indices")
            else:
                lines.append(f"property {_PLY_TYPES[dtype[field].str[1:]]} {field}")
    lines.append("end_header")
    return "\n".join(lines) + "\n"


_PLY_TYPES = {"f4": "float", "f8": "double", "u1": "uchar", "i1": "char", "u2": "ushort",
              "i2": "short", "u4": "uint", "i4": "int"}


def assemble_ply(path: Path, elements: list[tuple[str, np.dtype, int]], bodies: list[Path]
                 ) -> Path:
    """Write a PLY atomically from body files already in the packed layout of ``elements``
    (name, dtype, count), in order; the bodies are deleted. Streams, so a city's mesh never has
    to be in memory at once."""
    header = _header(elements).encode("ascii")

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as out:
            out.write(header)
            for body in bodies:
                with open(body, "rb") as src:
                    shutil.copyfileobj(src, out, length=1 << 24)

    atomic_write(path, write)
    for body in bodies:
        body.unlink()
    return path


def _packed(columns: dict[str, np.ndarray], types: dict[str, str], n: int,
            head: list | None = None) -> np.ndarray:
    dtype = np.dtype((head or []) + [(k, "<" + types[k].lstrip("<")) for k in columns])
    out = np.empty(n, dtype)
    for k, values in columns.items():
        out[k] = values
    return out


def write_ply(path: Path, vertices: np.ndarray, faces: np.ndarray | None = None,
              vertex: dict[str, tuple[np.ndarray, str]] | None = None,
              face: dict[str, tuple[np.ndarray, str]] | None = None) -> int:
    """Write ``vertices`` (float32 x y z), optional triangles and extra properties given as
    ``{name: (values, numpy type such as "u1")}``, atomically; returns the file size."""
    path = Path(path)
    vertices = np.asarray(vertices)
    vcols = {"x": vertices[:, 0], "y": vertices[:, 1], "z": vertices[:, 2]}
    vtypes = dict.fromkeys(vcols, "f4")
    for name, (values, kind) in (vertex or {}).items():
        vcols[name], vtypes[name] = values, kind
    v = _packed(vcols, vtypes, len(vertices))
    elements, parts = [("vertex", v.dtype, len(v))], [v]
    if faces is not None:
        faces = np.asarray(faces).reshape(-1, 3)
        fcols = {k: values for k, (values, _) in (face or {}).items()}
        f = _packed(fcols, {k: kind for k, (_, kind) in (face or {}).items()}, len(faces),
                    FACE_INDICES)
        f["n"], f["v"] = 3, faces
        elements.append(("face", f.dtype, len(f)))
        parts.append(f)
    header = _header(elements).encode("ascii")

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as out:
            out.write(header)
            for part in parts:
                out.write(part.tobytes())

    atomic_write(path, write)
    return path.stat().st_size


def read_ply(path: Path, what: str, elements: tuple[str, ...] = ("vertex",), **kwargs):
    """``PlyData.read`` that answers a missing, unreadable or incomplete file with a DataError
    naming it (``what`` says which file it should have been)."""
    from plyfile import PlyData, PlyParseError

    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: {what} does not exist.")
    try:
        ply = PlyData.read(str(path), **kwargs)
    except (PlyParseError, ValueError, OSError) as err:
        raise DataError(f"{path}: cannot be read as the {what} ({err}).") from None
    for name in elements:
        if name not in ply:
            raise DataError(f"{path}: the {what} has no '{name}' element.")
    return ply


def read_mesh(path: Path, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64, triangles (F, 3) int64 and the raw vertex and face records.

    A mesh that is not triangles with indices into its own vertices, or whose vertices are not
    finite, is one sentence: eval and the viewer index the vertices by the faces.
    """
    from panomap.io.declared_size import check_ply

    path = Path(path)
    if path.is_file():
        check_ply(path)  # a header claiming 10^12 faces must not size plyfile's buffers
    elements = ("vertex", "face")
    # All faces are triangles; telling plyfile so makes it read them as one array (much faster).
    try:
        ply = read_ply(path, what, elements, known_list_len={"face": {"vertex_indices": 3}})
    except DataError:  # e.g. a PLY with other polygons: read it the general way
        ply = read_ply(path, what, elements)
    v, f = ply["vertex"].data, ply["face"].data
    # A list property comes back as an object column, which no numeric cast below accepts.
    listed = [n for n in (v.dtype.names or ()) if v.dtype[n].kind == "O"] + [
        n for n in (f.dtype.names or ()) if n != "vertex_indices" and f.dtype[n].kind == "O"]
    if listed:
        raise DataError(f"{path}: the {what}'s property '{listed[0]}' is a list; panomap's "
                        "meshes hold one number per vertex or face in each property.")
    for key in "xyz":
        if key not in (v.dtype.names or ()):
            raise DataError(f"{path}: the {what} has no per-vertex '{key}' property.")
    if "vertex_indices" not in (f.dtype.names or ()):
        raise DataError(f"{path}: the {what} has no per-face 'vertex_indices' list.")
    try:
        faces = (np.vstack(f["vertex_indices"]).astype(np.int64) if len(f)
                 else np.zeros((0, 3), dtype=np.int64))
    except (ValueError, TypeError):  # ragged rows, or not a list
        faces = np.zeros((0, 0))
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise DataError(f"{path}: the {what} has faces that are not triangles.")
    xyz = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(xyz)):
        raise DataError(f"{path}: the {what} has faces whose vertex indices are outside its "
                        f"{len(xyz)} vertices.")
    if not np.isfinite(xyz).all():
        raise DataError(f"{path}: the {what} has vertices that are not finite numbers.")
    return xyz, faces, v, f


def semantic_of(records: np.ndarray, space: str, path: Path, where: str) -> np.ndarray:
    """The ``space`` (``semantic_train`` or ``semantic_raw``) class ids of PLY records, or the
    legacy ``semantic`` property; a DataError naming the file when neither is there."""
    names = records.dtype.names or ()
    for key in (space, LEGACY_SEMANTIC):
        if key in names:
            ids = np.asarray(records[key], dtype=np.int64)
            # Train ids index the 20-class colour table and legend: 200 was an IndexError.
            if space == SEMANTIC_TRAIN and ids.size and (ids.min() < 0
                                                         or ids.max() >= NUM_TRAIN_CLASSES):
                bad = int(ids[(ids < 0) | (ids >= NUM_TRAIN_CLASSES)][0])
                raise DataError(f"{path}: holds the per-{where} class id {bad}, outside the "
                                f"{NUM_TRAIN_CLASSES} train classes (0-{NUM_TRAIN_CLASSES - 1}).")
            return ids
    raise DataError(f"{path}: has no per-{where} '{space}' property.")


def write_semantic_ply(path: Path, vertices: np.ndarray, faces: np.ndarray,
                       colors: np.ndarray, semantic: np.ndarray,
                       confidence: np.ndarray | None = None) -> int:
    """The scene mesh: per-vertex colour, ``semantic_train`` and, when given, the float
    ``confidence`` (panomap.mesh.confidence); returns the file size."""
    colors = np.asarray(colors)
    vertex = {"red": (colors[:, 0], "u1"), "green": (colors[:, 1], "u1"),
              "blue": (colors[:, 2], "u1"), SEMANTIC_TRAIN: (semantic, "u1")}
    if confidence is not None:
        vertex[CONFIDENCE] = (np.asarray(confidence, np.float32), "f4")
    return write_ply(path, vertices, faces, vertex=vertex)


def read_semantic_ply(path: Path) -> dict[str, np.ndarray]:
    """``vertices``, ``faces``, ``colors``, ``semantic`` (train ids) and ``confidence`` (None in
    a mesh written without it) of a scene mesh."""
    path = Path(path)
    xyz, faces, v, _ = read_mesh(path, "mesh file")
    for key in ("red", "green", "blue"):
        if key not in v.dtype.names:
            raise DataError(f"{path}: has no per-vertex '{key}' property.")
    return {"vertices": xyz, "faces": faces,
            "colors": np.stack([v["red"], v["green"], v["blue"]], axis=1),
            "semantic": semantic_of(v, SEMANTIC_TRAIN, path, "vertex").astype(np.uint8),
            "confidence": _confidence_of(v, path)}


def _confidence_of(records: np.ndarray, path: Path) -> np.ndarray | None:
    if CONFIDENCE not in (records.dtype.names or ()):
        return None
    conf = np.asarray(records[CONFIDENCE], np.float32)
    if not np.all((conf >= 0) & (conf <= 1)):  # NaN fails too
        raise DataError(f"{path}: holds per-vertex confidences outside [0, 1].")
    return conf
