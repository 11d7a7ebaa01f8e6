"""The one place where panomap chooses a torch device.

Nothing else in the package calls into ``torch.cuda``: a CPU-only machine must never touch it
unless the user asked for ``cuda`` explicitly.
"""

from __future__ import annotations

from typing import Literal

import torch

from panomap.errors import ConfigError

DeviceName = Literal["auto", "cpu", "cuda"]


def pick_device(name: str = "auto") -> torch.device:
    """Resolve ``auto|cpu|cuda`` to a torch device; ``auto`` means cuda when it is available."""
    if name == "cpu":
        return torch.device("cpu")
    if name == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError("--device cuda was asked for, but torch sees no CUDA device here.")
        return torch.device("cuda")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    raise ConfigError(f"Unknown device '{name}': use auto, cpu or cuda.")
