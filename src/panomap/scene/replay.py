"""The bounded replay memory of past keyframes: a voxel-hashed reservoir.

Storing every keyframe grows to ~9 GB on KITTI 00. Instead the memory keeps, in every voxel of
``voxel_size_m``, a uniform random sample of at most ``per_voxel`` of all points ever observed
there (reservoir sampling done the vectorised way: every point draws a random key once, and a
voxel keeps the points with the largest keys). When the total would pass ``max_points`` the
per-voxel quota shrinks (down to 1) so spatial coverage stays even; only if one point per voxel
is still too many are whole voxels evicted at random. Points keep their normal, train id
(0 = unlabelled, ignored by the semantic loss), an instance-vicinity flag and their keyframe.
"""

from __future__ import annotations

import numpy as np

from panomap.io.voxels import voxel_keys

FIELDS = {
    "xyz": (np.float32, 3),
    "normal": (np.float32, 3),
    "label": (np.uint8, 0),
    "near_instance": (np.bool_, 0),
    "keyframe": (np.int32, 0),
    "key": (np.float32, 0),
    "voxel": (np.int64, 0),
}


def _empty(n: int = 0) -> dict[str, np.ndarray]:
    return {k: np.zeros((n, w) if w else n, dtype=t) for k, (t, w) in FIELDS.items()}


def _sorted(d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``d`` sorted by voxel, then by descending key (ties in their order: a stable sort)."""
    order = np.lexsort((-d["key"], d["voxel"]))
    return {k: v[order] for k, v in d.items()}


class ReplayMemory:
    def __init__(self, voxel_size_m: float, per_voxel: int, max_points: int):
        self.voxel_size_m = voxel_size_m
        self.per_voxel = per_voxel
        self.max_points = max_points
        self.data = _empty()
        # The sensor position of every keyframe (row = keyframe number): 12 bytes a keyframe
        # give each point its ray, for the ray samples, instead of 12 bytes a point.
        self.origins = np.zeros((0, 3), dtype=np.float32)

    def __len__(self) -> int:
        return int(self.data["xyz"].shape[0])

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in self.data.values()) + self.origins.nbytes)

    def set_origin(self, keyframe: int, origin_m: np.ndarray) -> None:
        """Record where keyframe ``keyframe`` was seen from."""
        if keyframe >= len(self.origins):
            grown = np.zeros((keyframe + 1, 3), dtype=np.float32)
            grown[: len(self.origins)] = self.origins
            self.origins = grown
        self.origins[keyframe] = origin_m

    def with_origins(self) -> dict[str, np.ndarray]:
        """The points with an ``origin`` array (their keyframe's sensor position)."""
        kf = self.data["keyframe"]
        if len(kf) and int(kf.max()) >= len(self.origins):
            raise ValueError("the replay memory has points of keyframes with no recorded origin")
        return {**self.data, "origin": self.origins[kf] if len(kf) else np.zeros((0, 3),
                                                                                 np.float32)}

    def insert(self, points: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        """Add one keyframe (a dict with xyz, normal, label, near_instance, keyframe)."""
        points = {k: v for k, v in points.items() if k in FIELDS}
        n = len(points["xyz"])
        new = {k: np.asarray(points[k], dtype=FIELDS[k][0]) for k in points}
        new["key"] = rng.random(n, dtype=np.float32)
        new["voxel"] = voxel_keys(new["xyz"], self.voxel_size_m)
        merged = self._merge_sorted(new)
        if merged is None:
            merged = _sorted({k: np.concatenate([self.data[k], new[k]]) for k in FIELDS})
        self.data = self._trim(merged, rng)

    def _merge_sorted(self, new: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
        """The memory and ``new`` in (voxel, descending key) order without sorting it all: only
        the voxels the new points touch are sorted, then put back between the others, which
        kept their order since the last trim. The result is exactly the full sort's (ties keep
        the memory's rows first, as a stable sort of the concatenation does; a test compares
        the two). None when the memory is not in that order (a state from elsewhere): the
        caller sorts it all."""
        old = self.data
        vox = old["voxel"]
        if len(vox) == 0 or np.any(vox[1:] < vox[:-1]):
            return None
        touched = np.unique(new["voxel"])
        lo, hi = np.searchsorted(vox, touched, "left"), np.searchsorted(vox, touched, "right")
        marks = np.zeros(len(vox) + 1, np.int64)
        np.add.at(marks, lo, 1)
        np.add.at(marks, hi, -1)
        in_touched = np.cumsum(marks[:-1]) > 0
        group = _sorted({k: np.concatenate([old[k][in_touched], new[k]]) for k in FIELDS})
        rest = {k: v[~in_touched] for k, v in old.items()}
        at = np.searchsorted(rest["voxel"], group["voxel"], "left")
        return {k: np.insert(rest[k], at, group[k], axis=0) for k in FIELDS}

    def _trim(self, d: dict[str, np.ndarray], rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Keep each voxel's best ``quota`` points of ``d``, which is in (voxel, descending
        key) order: rank 0 is each voxel's best point."""
        vox = d["voxel"]
        starts = np.flatnonzero(np.r_[True, vox[1:] != vox[:-1]])
        counts = np.diff(np.r_[starts, len(vox)])
        rank = np.arange(len(vox)) - np.repeat(starts, counts)
        quota = self._quota(counts)
        keep = rank < quota
        if quota == 1 and keep.sum() > self.max_points:
            # Even one point per voxel is too many: keep a random subset of voxels.
            first = np.flatnonzero(keep)
            keep[:] = False
            keep[rng.choice(first, self.max_points, replace=False)] = True
        return {k: v[keep] for k, v in d.items()}

    def _quota(self, counts: np.ndarray) -> int:
        """The largest per-voxel quota <= per_voxel whose total fits max_points (at least 1)."""
        for q in range(self.per_voxel, 0, -1):
            if np.minimum(counts, q).sum() <= self.max_points:
                return q
        return 1

    def thinned(self, voxel_m: float | None) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the points (xyz, label), one per ``voxel_m`` voxel (None: all of them),
        a labelled point preferred in each voxel so that thinning does not lose colours."""
        d = self.data
        if voxel_m is None or len(d["xyz"]) == 0:
            return d["xyz"].copy(), d["label"].copy()
        order = np.argsort(d["label"] == 0, kind="stable")
        _, first = np.unique(voxel_keys(d["xyz"][order], voxel_m), return_index=True)
        keep = np.sort(order[first])
        return d["xyz"][keep].copy(), d["label"][keep].copy()

    def state_dict(self) -> dict:
        # Only the points: the quota is recomputed from the config's per_voxel on every insert.
        return {**{k: v.copy() for k, v in self.data.items()}, "origins": self.origins.copy()}

    def load_state_dict(self, state: dict) -> None:
        self.data = {k: np.asarray(state[k], dtype=FIELDS[k][0]) for k in FIELDS}
        origins = state.get("origins")
        self.origins = (np.zeros((0, 3), np.float32) if origins is None
                        else np.asarray(origins, np.float32).reshape(-1, 3))
