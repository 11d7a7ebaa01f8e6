"""Query a finished map: ``SceneMap.load(RUN).sdf(xyz)`` in world metres, in chunks.

This is the stable interface for downstream users (meshing, evaluation, planners): numpy in,
numpy out, world metres, no knowledge of the normalisation needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from panomap.errors import DataError
from panomap.scene.checkpoint import (
    SCENE_MODEL_NAME,
    check_normalizer,
    check_points_state,
    load_state,
    load_weights,
    restoring,
)
from panomap.scene.model import SceneModel, model_bytes
from panomap.scene.model_check import check_weights_fit, model_config_of
from panomap.scene.normalize import Normalizer


class SceneMap:
    """A trained scene model with its normalisation and its labelled map points."""

    def __init__(
        self,
        model: SceneModel,
        normalizer: Normalizer,
        map_xyz_m: np.ndarray,
        map_train_ids: np.ndarray,
        device: torch.device | None = None,
        chunk_points: int = 65_536,
        stats: dict | None = None,
    ):
        self.device = device or torch.device("cpu")
        self.model = model.to(self.device).eval()
        self.normalizer = normalizer
        self._map_xyz = np.asarray(map_xyz_m, dtype=np.float32)
        self._map_ids = np.asarray(map_train_ids, dtype=np.uint8)
        self.chunk_points = chunk_points
        self.stats = dict(stats or {})  # the training summary saved with the map

    @classmethod
    def load(cls, run_dir: str | Path, device: torch.device | str | None = None) -> SceneMap:
        """Load ``RUN/scene_model.safetensors``; the device defaults to the CPU (no CUDA call).

        One model: ``panomap.tiles.load_map`` loads a tiled run or an untiled one.
        """
        path = Path(run_dir) / SCENE_MODEL_NAME
        blob = load_state(path, ("model_config", "state_dict", "normalizer", "map_xyz_m",
                                 "map_train_ids"))
        with restoring(path):
            cfg = model_config_of(blob["model_config"], path)
            normalizer = check_normalizer(Normalizer.from_state_dict(blob["normalizer"]), path)
            xyz, ids = np.asarray(blob["map_xyz_m"]), np.asarray(blob["map_train_ids"])
        check_points_state({"xyz": xyz, "label": ids}, path)
        if xyz.dtype.kind != "f" or ids.dtype.kind not in "ui":
            raise DataError(f"{path}: its map points or labels have the wrong dtype.")
        stats = blob.get("stats", {})
        if not isinstance(stats, dict) or not all(
                isinstance(stats.get(k, 0), int) for k in ("replay_bytes", "optimizer_bytes")):
            raise DataError(f"{path}: its training summary ('stats') is not a panomap one.")
        check_weights_fit(cfg, normalizer.half_extent_m, blob["state_dict"], path)  # no memory
        model = SceneModel(cfg, normalizer.half_extent_m)
        load_weights(model, blob["state_dict"], path)
        dev = torch.device(device) if device is not None else None
        return cls(model, normalizer, xyz, ids, device=dev, stats=stats)

    @property
    def bounds_min_m(self) -> np.ndarray:
        return self.normalizer.bounds_min_m.copy()

    @property
    def bounds_max_m(self) -> np.ndarray:
        return self.normalizer.bounds_max_m.copy()

    @property
    def model_bytes(self) -> int:
        return model_bytes(self.model)

    def _query(self, xyz_m: np.ndarray, sdf: bool, semantics: bool):
        """The fused inference query (SceneModel.query) of world points, in chunks."""
        xyz_m = np.asarray(xyz_m, dtype=np.float64).reshape(-1, 3)
        f_out = np.empty(len(xyz_m), np.float32) if sdf else None
        z_out = None
        for i in range(0, max(len(xyz_m), 1), self.chunk_points):
            unit = self.normalizer.to_unit(xyz_m[i : i + self.chunk_points])
            f, z = self.model.query(torch.from_numpy(unit).to(self.device), sdf, semantics)
            if f is not None:
                f_out[i : i + len(unit)] = f.cpu().numpy()
            if z is not None:
                z = z.cpu().numpy()
                if z_out is None:
                    z_out = np.empty((len(xyz_m), z.shape[1]), np.float32)
                z_out[i : i + len(unit)] = z
        return f_out, z_out

    def sdf(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N,) signed distance in metres; positive in free space."""
        return self._query(xyz_m, True, False)[0]

    def semantic_logits(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N, 20) logits of the semantic head."""
        return self._query(xyz_m, False, True)[1]

    def semantic_probs(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N, 20) class probabilities; class 0 ('ignored') is never trained, so stays small."""
        return torch.softmax(torch.from_numpy(self.semantic_logits(xyz_m)), -1).numpy()

    def semantics(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N,) train ids (argmax of the semantic head)."""
        return self.semantic_logits(xyz_m).argmax(-1).astype(np.uint8)

    def sdf_and_semantics(self, xyz_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) SDF and (N,) train ids from one encoding pass (the viewer, eval)."""
        f, z = self._query(xyz_m, True, True)
        return f, z.argmax(-1).astype(np.uint8)

    def map_points(self) -> tuple[np.ndarray, np.ndarray]:
        """The replay memory: on-surface map points (M,3) in world metres and their train ids."""
        return self._map_xyz.copy(), self._map_ids.copy()
