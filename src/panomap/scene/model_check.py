"""Check a saved network against its model config before the real model is built.

A scene model file carries its own model config. Building ``SceneModel(cfg)`` first and then
finding that the tensors do not fit would allocate whatever the config asks for (a crafted
``hidden_dim`` or grid size), so the model is first built on PyTorch's ``meta`` device, which
records shapes and allocates nothing, and the file's tensors are loaded into that. Only a file
whose tensors fit is then built for real, and its memory is then that of the file's own tensors.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import torch
from pydantic import ValidationError

# Imported here, before any meta-device block: make_encoding imports the grids lazily, and a
# module first imported inside ``with torch.device("meta")`` makes its module-level tensors
# (the grids' corner table) meta tensors for the whole process.
import panomap.scene.hash_grid  # noqa: F401
import panomap.scene.sparse_grid  # noqa: F401
from panomap.config import ModelConfig
from panomap.errors import DataError
from panomap.scene.checkpoint import load_weights
from panomap.scene.model import SceneModel


def model_config_of(doc: object, path: Path) -> ModelConfig:
    """The file's ``model_config``, validated (bounds included) into one sentence on error."""
    try:
        return ModelConfig.model_validate(doc)
    except ValidationError as err:
        first = err.errors()[0]
        key = ".".join(str(p) for p in first["loc"]) or "model_config"
        raise DataError(f"{path}: its model config is not one panomap can build ('{key}': "
                        f"{first['msg']}).") from None


def check_weights_fit(cfg: ModelConfig, half_extent_m: float, state: object, path: Path) -> None:
    """Refuse, in one sentence naming ``path``, weights whose names or shapes are not those of
    the network ``cfg`` describes (the config's fields are already bounded by pydantic)."""
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor)
                                              for v in state.values()):
        raise DataError(f"{path}: its weights ('state_dict') are not a dict of tensors.")
    try:
        with torch.device("meta"):
            model = SceneModel(cfg, half_extent_m)
    except (ValueError, RuntimeError, OverflowError):  # e.g. a sparse grid finer than 2^21 cells
        raise DataError(f"{path}: its model config describes a network that cannot be built "
                        "(grid cells too fine for the scene?).") from None
    with warnings.catch_warnings():  # "copying into a meta tensor is a no-op": that is the point
        warnings.simplefilter("ignore", UserWarning)
        load_weights(model, state, path)
