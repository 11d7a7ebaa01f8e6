"""Atomic, pickle-free saving of the training state and of the exported scene model.

Both files are safetensors with a JSON header (:mod:`panomap.io.tensorfile`): opening a map that
someone shared never runs code from it. Each is written to a temporary name, fsynced and renamed,
so a run killed at any moment leaves either the old or the new file, never half.
Run folders from before this format (``checkpoint.pt``, ``scene_model.pt``) are refused with a
sentence naming ``panomap convert-legacy``, which rewrites them once.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch

from panomap.errors import ConfigError, DataError
from panomap.io import tensorfile

CHECKPOINT_NAME = "checkpoint.safetensors"
SCENE_MODEL_NAME = "scene_model.safetensors"
CHECKPOINT_KIND = "panomap-checkpoint-2"
SCENE_MODEL_KIND = "panomap-scene-model-2"
LEGACY_CHECKPOINT_NAME = "checkpoint.pt"
# The old pickle names, and which new file and kind each one becomes.
LEGACY = {LEGACY_CHECKPOINT_NAME: (CHECKPOINT_NAME, CHECKPOINT_KIND),
          "scene_model.pt": (SCENE_MODEL_NAME, SCENE_MODEL_KIND)}
# Settings that say how a run is executed, not what it learns: a resume may change them.
RESUMABLE_CHANGES = {"train.device", "train.num_threads"}
# How a run went, not what it made: kept out of the map so equal maps are equal bytes.
WALL_CLOCK_STATS = ("train_s", "points_per_s", "surface_points_per_s", "wall_s", "threads")
CHECKED_SECTIONS = ("data", "scene", "sampling", "loss", "model", "train")


def convert_hint(path: Path) -> str:
    return f"convert the run folder once with 'panomap convert-legacy {Path(path).parent}'"


def _kind_of(path: Path) -> str:
    return CHECKPOINT_KIND if Path(path).name == CHECKPOINT_NAME else SCENE_MODEL_KIND


def save_state(state: dict, path: Path) -> Path:
    """Write a checkpoint or a scene model (chosen by the file name) atomically."""
    return tensorfile.save(path, state, _kind_of(path))


def load_state(path: Path, keys: tuple[str, ...] = ()) -> dict:
    """Load a checkpoint or a scene model that must hold ``keys``."""
    path = Path(path)
    legacy = [path.with_name(old) for old, (new, _) in LEGACY.items() if new == path.name]
    if not path.is_file() and legacy and legacy[0].is_file():
        raise DataError(f"{legacy[0]}: is in the old pickle-based format, which is no longer "
                        f"opened because loading it could run code; {convert_hint(path)}.")
    if not path.is_file():
        raise DataError(f"{path}: no such file; was the run finished or checkpointed?")
    blob = tensorfile.load(path, _kind_of(path), convert_hint(path))
    missing = [k for k in keys if not isinstance(blob, dict) or k not in blob]
    if missing:
        raise DataError(f"{path}: is not a panomap file of this kind (no {', '.join(missing)}).")
    return blob


@contextmanager
def restoring(path: Path) -> Iterator[None]:
    """Turn what a damaged (or hand-edited) state raises while it is restored into one sentence:
    the file loaded, but its parts do not fit together."""
    try:
        yield
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, RuntimeError):
        raise DataError(f"{path}: is a damaged panomap checkpoint (its parts are missing or do "
                        "not fit the model, optimiser or replay memory).") from None


def check_normalizer(norm, path: Path):
    """A normaliser from a file: two finite (3,) bounds with max > min on every axis."""
    lo, hi = norm.bounds_min_m, norm.bounds_max_m
    if not (lo.shape == hi.shape == (3,) and np.all(np.isfinite(hi - lo)) and np.all(hi > lo)):
        raise DataError(f"{path}: holds scene bounds that are not a finite box.")
    return norm


def check_points_state(memory: object, path: Path, xyz_key: str = "xyz") -> None:
    """The replay memory's arrays: one row per point in every field, (N, 3) positions."""
    ok = isinstance(memory, dict) and all(isinstance(v, np.ndarray) for v in memory.values())
    if ok and xyz_key in memory:
        n = len(memory[xyz_key]) if memory[xyz_key].ndim else -1
        ok = memory[xyz_key].shape == (n, 3) and all(
            v.ndim >= 1 and len(v) == n for v in memory.values())
    if not ok:
        raise DataError(f"{path}: its replay memory arrays do not have one row per point.")


def load_weights(model: torch.nn.Module, state: dict, path: Path) -> None:
    """``model.load_state_dict`` that names the file when its network differs from the config."""
    try:
        model.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError):
        raise DataError(f"{path}: its network does not match the model config it is loaded "
                        "with (another scene.model section?).") from None


def first_difference(old: Any, new: Any, prefix: str = "") -> str | None:
    """The dotted key of the first setting that differs between two config dicts, or None."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in list(old) + [k for k in new if k not in old]:
            key = f"{prefix}{k}"
            if key in RESUMABLE_CHANGES:
                continue
            if k not in old or k not in new:
                return key
            found = first_difference(old[k], new[k], key + ".")
            if found:
                return found
        return None
    return None if old == new else prefix.rstrip(".")


def check_same_config(saved: dict, current: dict, path: Path) -> None:
    """Refuse to resume a checkpoint under settings it was not trained with (``--force``
    skips this check)."""
    for section in CHECKED_SECTIONS:
        key = first_difference(saved.get(section), current.get(section), section + ".")
        if key:
            raise ConfigError(f"{path}: was trained with another '{key}' than the run's "
                              "config.yaml now gives; restore it, or pass --force to resume "
                              "anyway.")


def save_scene_model(
    run_dir: Path, model: torch.nn.Module, model_config: dict, normalizer_state: dict,
    map_xyz_m, map_train_ids, stats: dict | None = None,
) -> Path:
    """Write ``RUN/scene_model.safetensors``: what :class:`panomap.scene.SceneMap` needs."""
    blob = {
        "format": 2,
        "model_config": model_config,
        "state_dict": (model.export_state_dict(model_config.get("save_dtype", "float32"))
                       if hasattr(model, "export_state_dict")
                       else {k: v.detach().cpu() for k, v in model.state_dict().items()}),
        "normalizer": normalizer_state,
        "map_xyz_m": torch.as_tensor(np.ascontiguousarray(map_xyz_m, dtype=np.float32)),
        "map_train_ids": torch.as_tensor(np.ascontiguousarray(map_train_ids, dtype=np.uint8)),
        # Wall-clock numbers stay in map_summary.json: without them the same seed and threads
        # give the same bytes, which is how a rerun or a resume is checked.
        "stats": {k: v for k, v in (stats or {}).items() if k not in WALL_CLOCK_STATS},
    }
    return save_state(blob, Path(run_dir) / SCENE_MODEL_NAME)
