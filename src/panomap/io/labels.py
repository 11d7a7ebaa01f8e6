"""The SemanticKITTI class table, written from the published ``semantic-kitti.yaml``.

Raw ids are what ``.label`` files store (low 16 bits). Training ids are the 19 evaluated classes
plus 0 = ignored, after ``learning_map``. Moving classes (252-259) map to their static class and
carry ``moving=True`` so that dynamic-object removal can drop them before mapping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RawClass:
    raw_id: int
    name: str
    color_rgb: tuple[int, int, int]
    train_id: int
    moving: bool = False


# (raw id, name, BGR colour as in semantic-kitti.yaml, learning_map target)
_TABLE: tuple[tuple[int, str, tuple[int, int, int], int], ...] = (
    (0, "unlabeled", (0, 0, 0), 0),
    (1, "outlier", (0, 0, 255), 0),
    (10, "car", (245, 150, 100), 1),
    (11, "bicycle", (245, 230, 100), 2),
    (13, "bus", (250, 80, 100), 5),
    (15, "motorcycle", (150, 60, 30), 3),
    (16, "on-rails", (255, 0, 0), 5),
    (18, "truck", (180, 30, 80), 4),
    (20, "other-vehicle", (255, 0, 0), 5),
    (30, "person", (30, 30, 255), 6),
    (31, "bicyclist", (200, 40, 255), 7),
    (32, "motorcyclist", (90, 30, 150), 8),
    (40, "road", (255, 0, 255), 9),
    (44, "parking", (255, 150, 255), 10),
    (48, "sidewalk", (75, 0, 75), 11),
    (49, "other-ground", (75, 0, 175), 12),
    (50, "building", (0, 200, 255), 13),
    (51, "fence", (50, 120, 255), 14),
    (52, "other-structure", (0, 150, 255), 0),
    (60, "lane-marking", (170, 255, 150), 9),
    (70, "vegetation", (0, 175, 0), 15),
    (71, "trunk", (0, 60, 135), 16),
    (72, "terrain", (80, 240, 150), 17),
    (80, "pole", (150, 240, 255), 18),
    (81, "traffic-sign", (0, 0, 255), 19),
    (99, "other-object", (255, 255, 50), 0),
    (252, "moving-car", (245, 150, 100), 1),
    (253, "moving-bicyclist", (200, 40, 255), 7),
    (254, "moving-person", (30, 30, 255), 6),
    (255, "moving-motorcyclist", (90, 30, 150), 8),
    (256, "moving-on-rails", (255, 0, 0), 5),
    (257, "moving-bus", (250, 80, 100), 5),
    (258, "moving-truck", (180, 30, 80), 4),
    (259, "moving-other-vehicle", (255, 0, 0), 5),
)

RAW_CLASSES: dict[int, RawClass] = {
    rid: RawClass(rid, name, (bgr[2], bgr[1], bgr[0]), tid, moving=rid >= 252)
    for rid, name, bgr, tid in _TABLE
}

# learning_map_inv: the raw id whose name and colour stand for each training class.
_TRAIN_TO_RAW = {0: 0, 1: 10, 2: 11, 3: 15, 4: 18, 5: 20, 6: 30, 7: 31, 8: 32, 9: 40, 10: 44,
                 11: 48, 12: 49, 13: 50, 14: 51, 15: 70, 16: 71, 17: 72, 18: 80, 19: 81}

NUM_TRAIN_CLASSES = 20  # 19 evaluated classes + 0 = ignored
IGNORE_TRAIN_ID = 0
OUTLIER_RAW_ID = 1
TRAIN_NAMES: tuple[str, ...] = tuple(RAW_CLASSES[_TRAIN_TO_RAW[t]].name for t in range(20))
TRAIN_COLORS_RGB = np.array(
    [RAW_CLASSES[_TRAIN_TO_RAW[t]].color_rgb for t in range(20)], dtype=np.uint8
)

# Lookup tables over the whole 16-bit raw id space; -1 marks ids unknown to the table.
_LUT_SIZE = 1 << 16
_RAW_TO_TRAIN = np.full(_LUT_SIZE, -1, dtype=np.int16)
_RAW_MOVING = np.zeros(_LUT_SIZE, dtype=bool)
_RAW_COLORS = np.zeros((_LUT_SIZE, 3), dtype=np.uint8)
for _c in RAW_CLASSES.values():
    _RAW_TO_TRAIN[_c.raw_id] = _c.train_id
    _RAW_MOVING[_c.raw_id] = _c.moving
    _RAW_COLORS[_c.raw_id] = _c.color_rgb


def all_known(raw: np.ndarray) -> bool:
    """Whether every id in ``raw`` (low-16-bit semantic ids) is in the class table: one table
    look-up per point, a third of the cost of :func:`unknown_raw_ids`' sort on every scan read."""
    return bool((_RAW_TO_TRAIN[np.asarray(raw, dtype=np.uint16)] >= 0).all())


def unknown_raw_ids(raw: np.ndarray) -> np.ndarray:
    """The sorted raw ids in ``raw`` that the class table does not know."""
    ids = np.unique(np.asarray(raw, dtype=np.uint32))
    ids = ids[ids < _LUT_SIZE]  # callers pass low-16-bit semantic ids
    return ids[_RAW_TO_TRAIN[ids] < 0]


def to_train_ids(raw: np.ndarray) -> np.ndarray:
    """Map raw semantic ids to training ids (0..19); unknown ids raise ``ValueError``."""
    raw = np.asarray(raw).astype(np.int64)
    out = _RAW_TO_TRAIN[raw]
    if np.any(out < 0):
        bad = unknown_raw_ids(raw)
        raise ValueError(f"raw label ids {bad.tolist()} are not in the SemanticKITTI table")
    return out.astype(np.uint8)


def is_moving(raw: np.ndarray) -> np.ndarray:
    """True where a raw id is one of the moving classes 252-259."""
    return _RAW_MOVING[np.asarray(raw).astype(np.int64)]


def is_dynamic_or_outlier(raw: np.ndarray) -> np.ndarray:
    """Points the paper deletes before training: outliers (raw 1) and moving objects."""
    raw = np.asarray(raw).astype(np.int64)
    return _RAW_MOVING[raw] | (raw == OUTLIER_RAW_ID)


def raw_colors(raw: np.ndarray) -> np.ndarray:
    """RGB uint8 colours for raw ids."""
    return _RAW_COLORS[np.asarray(raw).astype(np.int64)]


def train_colors(train_ids: np.ndarray) -> np.ndarray:
    """RGB uint8 colours for training ids."""
    return TRAIN_COLORS_RGB[np.asarray(train_ids).astype(np.int64)]


def raw_name(raw_id: int) -> str:
    c = RAW_CLASSES.get(int(raw_id))
    return c.name if c else f"unknown({raw_id})"
