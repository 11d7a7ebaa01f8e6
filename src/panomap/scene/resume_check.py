"""The parts of a checkpoint that loading alone does not check, checked before ``--resume``.

``load_state_dict`` casts and copies what it is given: a crafted checkpoint with
``next_keyframe=1e9`` silently skipped all training, a label past the classes or an Adam moment
of the wrong shape failed later in a training step with a traceback, and a text in the stats was
written into map_summary.json. Each is one sentence naming the file here, before anything of the
trainer is replaced.
"""

from __future__ import annotations

from numbers import Real
from pathlib import Path

import numpy as np
import torch

from panomap.errors import DataError

_COUNTS = ("iterations", "points", "keyframes", "dropped_out_of_bounds", "removed_dynamic")


def _whole(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _bad(path: Path, what: str) -> DataError:
    return DataError(f"{path}: {what}; it is damaged or belongs to another run.")


def check_position(state: dict, path: Path, num_keyframes: int) -> None:
    """The stream position and the counters: whole numbers within the run's stream."""
    nk, fd = state["next_keyframe"], state["final_done"]
    if not _whole(nk) or nk > num_keyframes:
        raise _bad(path, f"its stream position (next_keyframe {nk!r}) is not a keyframe of the "
                         f"run's {num_keyframes}")
    # A final_done past final_iterations is a finished pass (a --force resume may lower it).
    if not _whole(fd):
        raise _bad(path, f"its final-pass position (final_done {fd!r}) is not a whole number")
    stats = state["stats"]
    terms = stats.get("last_terms")
    if not (all(_whole(stats.get(k)) for k in _COUNTS)
            and isinstance(stats.get("train_s"), Real) and stats["train_s"] >= 0
            and isinstance(terms, dict)
            and all(isinstance(k, str) and isinstance(v, Real) for k, v in terms.items())):
        raise _bad(path, "its training counters ('stats') are not the numbers panomap writes")


def check_memory(memory: dict, path: Path, num_classes: int) -> None:
    """Replay labels that the semantic head has a class for."""
    label = np.asarray(memory["label"])
    if label.size and (label.dtype.kind not in "ui" or int(label.max()) >= num_classes
                       or int(label.min()) < 0):
        raise _bad(path, f"its replay memory holds labels outside the model's {num_classes} "
                         "classes")


def check_weights(state: dict, model: torch.nn.Module, path: Path) -> None:
    """The saved weights have the live model's dtypes (load_state_dict would cast them)."""
    want = model.state_dict()
    for key, tensor in state.items():
        if key in want and isinstance(tensor, torch.Tensor) and tensor.dtype != want[key].dtype:
            raise _bad(path, f"its weight '{key}' is {tensor.dtype}, not {want[key].dtype}")


def check_optimizer(opt: torch.optim.Optimizer, path: Path) -> None:
    """After loading: every Adam moment has its parameter's shape, every step size is a
    positive number (Adam's own loader checks neither)."""
    for group in opt.param_groups:
        lr = group.get("lr")
        if not isinstance(lr, Real) or isinstance(lr, bool) or not lr > 0:
            raise _bad(path, f"its optimiser's learning rate {lr!r} is not a positive number")
        for p in group["params"]:
            for name, value in opt.state.get(p, {}).items():
                if name == "step":
                    ok = isinstance(value, (Real, torch.Tensor)) and (
                        not isinstance(value, torch.Tensor) or value.numel() == 1)
                else:
                    ok = not isinstance(value, torch.Tensor) or value.shape == p.shape
                if not ok:
                    raise _bad(path, f"its optimiser state '{name}' does not fit its parameter")
