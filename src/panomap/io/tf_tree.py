"""A ``/tf`` tree read from a recording, looked up at many stamps at once.

Each frame has one parent (as in tf2). A dynamic edge is a time series of parent-from-child
transforms, interpolated to a stamp (linear in translation, slerp in rotation); a static edge
(``/tf_static``) holds for all time. A stamp outside a dynamic edge's time range is an error, not
an extrapolation: a guessed pose puts the scan in the wrong place in the map without a word.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from panomap.errors import DataError
from panomap.io.poses import rotation_matrices


@dataclass
class Edge:
    parent: str
    child: str
    source: str  # the topic it came from, for messages
    times: np.ndarray | None  # (M,) seconds, sorted; None = static
    quat: np.ndarray  # (M, 4) x, y, z, w
    trans: np.ndarray  # (M, 3)

    def at(self, stamps: np.ndarray, where: str) -> np.ndarray:
        """(N, 4, 4) parent-from-child at ``stamps``."""
        n = len(stamps)
        out = np.tile(np.eye(4), (n, 1, 1))
        mats = rotation_matrices(self.quat)  # as the text-pose readers do: see convert
        if self.times is None:
            out[:, :3, :3], out[:, :3, 3] = mats[-1], self.trans[-1]
            return out
        t = self.times
        outside = (stamps < t[0]) | (stamps > t[-1])
        if outside.any():
            i = int(np.argmax(outside))
            raise DataError(
                f"{where}: scan {i} at t={stamps[i]:.6f} s lies outside the "
                f"{self.parent} -> {self.child} poses on {self.source} "
                f"({t[0]:.6f} .. {t[-1]:.6f} s), and panomap does not extrapolate poses."
            )
        hi = np.clip(np.searchsorted(t, stamps, side="left"), 1, max(len(t) - 1, 1))
        lo = hi - 1
        if len(t) == 1:
            lo = hi = np.zeros(n, int)
        span = t[hi] - t[lo]
        frac = np.divide(stamps - t[lo], span, out=np.zeros(n), where=span > 0)
        # A stamp on a sample takes that sample exactly (no slerp round-off), so a converted
        # recording gives back the very poses it was written from.
        exact_lo, exact_hi = stamps == t[lo], stamps == t[hi]
        r_lo = Rotation.from_quat(self.quat[lo])
        delta = (r_lo.inv() * Rotation.from_quat(self.quat[hi])).as_rotvec()
        rot = (r_lo * Rotation.from_rotvec(frac[:, None] * delta)).as_matrix()
        trans = self.trans[lo] + frac[:, None] * (self.trans[hi] - self.trans[lo])
        rot[exact_lo], trans[exact_lo] = mats[lo][exact_lo], self.trans[lo][exact_lo]
        rot[exact_hi], trans[exact_hi] = mats[hi][exact_hi], self.trans[hi][exact_hi]
        out[:, :3, :3], out[:, :3, 3] = rot, trans
        return out


class TfTree:
    """Collects transforms, then answers ``lookup(target, source, stamps)``."""

    def __init__(self) -> None:
        self._samples: dict[tuple[str, str], list] = defaultdict(list)
        self._static: set[tuple[str, str]] = set()
        self._sources: dict[tuple[str, str], str] = {}
        self._edges: dict[str, Edge] | None = None

    def add(self, parent: str, child: str, stamp_s: float, quat, trans, source: str,
            static: bool = False) -> None:
        parent, child = parent.lstrip("/"), child.lstrip("/")
        key = (parent, child)
        self._samples[key].append((float(stamp_s), tuple(quat), tuple(trans)))
        self._sources.setdefault(key, source)
        if static:
            self._static.add(key)
        self._edges = None

    @property
    def edges(self) -> dict[str, Edge]:
        """Child frame -> its edge; a child with two parents keeps the one seen more often."""
        if self._edges is None:
            by_child: dict[str, Edge] = {}
            for (parent, child), samples in sorted(self._samples.items(),
                                                   key=lambda kv: len(kv[1])):
                samples.sort(key=lambda s: s[0])
                times = np.array([s[0] for s in samples])
                keep = np.ones(len(times), bool)
                keep[1:] = np.diff(times) > 0  # a repeated stamp keeps its first sample
                static = (parent, child) in self._static
                by_child[child] = Edge(
                    parent, child, self._sources[(parent, child)],
                    None if static else times[keep],
                    np.array([s[1] for s in samples], np.float64)[keep],
                    np.array([s[2] for s in samples], np.float64)[keep])
            self._edges = by_child
        return self._edges

    def frames(self) -> list[str]:
        return sorted({f for e in self.edges.values() for f in (e.parent, e.child)})

    def chain(self, frame: str) -> list[str]:
        """``frame``, its parent, its grandparent ... up to the root."""
        out, seen = [frame], {frame}
        while out[-1] in self.edges:
            parent = self.edges[out[-1]].parent
            if parent in seen:
                break  # a cycle in a broken recording; stop rather than loop
            out.append(parent)
            seen.add(parent)
        return out

    def root(self, frame: str) -> str:
        return self.chain(frame)[-1]

    def lookup(self, target: str, source: str, stamps: np.ndarray, where: str) -> np.ndarray:
        """(N, 4, 4) target-from-source at each stamp, through their common ancestor."""
        target, source = target.lstrip("/"), source.lstrip("/")
        up_s, up_t = self.chain(source), self.chain(target)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            known = ", ".join(self.frames()) or "none"
            raise DataError(f"{where}: there is no transform between frames '{target}' and "
                            f"'{source}' (frames in the tree: {known}).")
        stamps = np.asarray(stamps, np.float64)
        return np.linalg.inv(self._up(up_t, common, stamps, where)) @ self._up(
            up_s, common, stamps, where)

    def _up(self, chain: list[str], ancestor: str, stamps: np.ndarray, where: str) -> np.ndarray:
        """ancestor-from-chain[0]: the edges from the frame up to ``ancestor``, composed."""
        out = np.tile(np.eye(4), (len(stamps), 1, 1))
        for frame in chain[: chain.index(ancestor)]:
            out = self.edges[frame].at(stamps, where) @ out
        return out
