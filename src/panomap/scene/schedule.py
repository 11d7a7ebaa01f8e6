"""The step size of the final pass over the replay memory."""

from __future__ import annotations

import math

from panomap.config import TrainConfig


def final_pass_lr(cfg: TrainConfig, done: float) -> float:
    """Cosine decay from ``learning_rate`` to ``final_lr_fraction`` of it as the final pass goes
    from ``done`` = 0 to 1: the last steps settle the table instead of moving it by the full
    step size. A function of the pass's position alone, so a resumed run continues the same
    schedule."""
    f = cfg.final_lr_fraction
    return cfg.learning_rate * (f + (1.0 - f) * 0.5 * (1.0 + math.cos(math.pi * done)))
