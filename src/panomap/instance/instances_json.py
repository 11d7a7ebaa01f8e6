"""Readers of the two ``instances.json`` files, checked field by field before anything uses them.

- ``RUN/instances/instances.json`` (written by ``panomap instances``): the completed cars.
- ``DATA/ground_truth/instances.json`` (written by ``panomap simulate``): the true cars.

Both come from folders people share, so every field is checked for its type and range, and
every file name in them must stay inside its folder (:mod:`panomap.io.safe_paths`): an id or a
mesh name cannot make the evaluation read or write outside the run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from panomap.errors import DataError
from panomap.io.safe_paths import inside, plain_name


def _load(path: Path):
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: does not exist.")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
        raise DataError(f"{path}: is not valid JSON.") from None


def _int(value, path: Path, what: str, lo: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo or value >= 2**31:
        raise DataError(f"{path}: {what} must be an integer >= {lo}, not {value!r}.")
    return value


def _floats(value, n: int, path: Path, what: str, positive: bool = False) -> list[float]:
    ok = (isinstance(value, list) and len(value) == n
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                  and (v > 0 or not positive) for v in value))
    if not ok:
        kind = "positive finite" if positive else "finite"
        raise DataError(f"{path}: {what} must be a list of {n} {kind} numbers, not {value!r}.")
    return [float(v) for v in value]


def _car_id(rec, path: Path, i: int) -> int:
    if not isinstance(rec, dict):
        raise DataError(f"{path}: entry {i} is not an object.")
    return _int(rec.get("instance_id"), path, f"entry {i}'s instance_id")


def read_completed(path: Path) -> dict:
    """The completed cars: ``{"cars": [{instance_id, center_m, size_m, yaw_rad, num_points,
    mesh}, ...]}``, each checked; ``mesh`` is a plain file name in the same folder."""
    path = Path(path)
    doc = _load(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("cars"), list):
        raise DataError(f"{path}: has no 'cars' list.")
    cars = []
    for i, rec in enumerate(doc["cars"]):
        iid = _car_id(rec, path, i)
        yaw = _floats([rec.get("yaw_rad")], 1, path, f"car {iid}'s yaw_rad")[0]
        cars.append({**rec, "instance_id": iid,
                     "center_m": _floats(rec.get("center_m"), 3, path, f"car {iid}'s center_m"),
                     "size_m": _floats(rec.get("size_m"), 3, path, f"car {iid}'s size_m", True),
                     "yaw_rad": yaw,
                     "num_points": _int(rec.get("num_points"), path, f"car {iid}'s num_points"),
                     "mesh": plain_name(rec.get("mesh"), path, f"car {iid}'s mesh")})
    return {**doc, "cars": cars}


def read_truth(path: Path) -> dict[int, dict]:
    """The true cars by instance id; each ``mesh`` is a path inside the file's folder."""
    path = Path(path)
    doc = _load(path)
    if not isinstance(doc, list):
        raise DataError(f"{path}: must hold a list of cars.")
    truth = {}
    for i, rec in enumerate(doc):
        iid = _car_id(rec, path, i)
        car_type = rec.get("car_type")
        if car_type is not None and not isinstance(car_type, str):
            raise DataError(f"{path}: car {iid}'s car_type must be a string.")
        truth[iid] = {**rec, "mesh_path": inside(path.parent, rec.get("mesh"), path,
                                                 f"car {iid}'s mesh")}
    return truth
