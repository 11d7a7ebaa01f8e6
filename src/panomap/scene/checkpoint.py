"""Atomic saving of the training state and of the exported scene model.

Every file is written to a temporary name in the same folder and then renamed with
``os.replace``, so a run killed at any moment leaves either the old or the new file, never half.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from panomap.errors import DataError

CHECKPOINT_NAME = "checkpoint.pt"
SCENE_MODEL_NAME = "scene_model.pt"


def atomic_torch_save(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        torch.save(obj, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def load_torch(path: Path, keys: tuple[str, ...] = ()) -> dict:
    """Load a panomap .pt file (plain dicts of tensors, numpy arrays and numbers) that must
    hold ``keys``."""
    if not path.is_file():
        raise DataError(f"{path}: no such file; was the run finished or checkpointed?")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # a truncated or foreign file
        why = err.__class__.__name__
        raise DataError(f"{path}: cannot be read as a panomap file ({why}).") from None
    missing = [k for k in keys if not isinstance(blob, dict) or k not in blob]
    if missing:
        raise DataError(f"{path}: is not a panomap file of this kind (no {', '.join(missing)}).")
    return blob


def load_weights(model: torch.nn.Module, state: dict, path: Path) -> None:
    """``model.load_state_dict`` that names the file when its network differs from the config."""
    try:
        model.load_state_dict(state)
    except RuntimeError:
        raise DataError(f"{path}: its network does not match the model config it is loaded "
                        "with (another scene.model section?).") from None


def save_scene_model(
    run_dir: Path, model: torch.nn.Module, model_config: dict, normalizer_state: dict,
    map_xyz_m, map_train_ids, stats: dict | None = None,
) -> Path:
    """Write ``RUN/scene_model.pt``: what :class:`panomap.scene.SceneMap` needs, nothing more."""
    blob = {
        "format": 1,
        "model_config": model_config,
        "state_dict": (model.export_state_dict(model_config.get("save_dtype", "float32"))
                       if hasattr(model, "export_state_dict")
                       else {k: v.detach().cpu() for k, v in model.state_dict().items()}),
        "normalizer": normalizer_state,
        # As tensors: torch stores them as raw bytes, where a pickled numpy array costs ~1.5x.
        "map_xyz_m": torch.as_tensor(np.ascontiguousarray(map_xyz_m, dtype=np.float32)),
        "map_train_ids": torch.as_tensor(np.ascontiguousarray(map_train_ids, dtype=np.uint8)),
        "stats": stats or {},
    }
    path = Path(run_dir) / SCENE_MODEL_NAME
    atomic_torch_save(blob, path)
    return path
