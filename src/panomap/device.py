"""The one place where panomap chooses a torch device and the number of CPU threads.

Nothing else in the package calls into ``torch.cuda``: a CPU-only machine must never touch it
unless the user asked for ``cuda`` explicitly. Every stage takes its thread count from
:func:`use_threads` (torch's intra-op threads, the compiled hash-grid kernels' pool and the
k-d tree queries alike), so ``train.num_threads`` means the same thing everywhere.
"""

from __future__ import annotations

import os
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


# --- threads ------------------------------------------------------------------------------------
# The thread count every stage's compute uses (torch's intra-op threads and the compiled
# hash-grid kernels' pool); None until a stage chooses one.
_threads: int | None = None


def cpu_count() -> int:
    """The cores this process may run on (its affinity mask, not the machine's total)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def pick_threads(setting: int | str | None = "auto") -> int:
    """Resolve a ``num_threads`` setting to a count. ``auto`` (or None) takes the cores that the
    1-minute load average leaves free, at least one: two threads win 1.6x on an idle 2-core box
    and lose 4x when another job holds a core, because a thread that waits for a busy core
    stalls the others at every synchronisation (BENCHMARKS.md "Threads")."""
    cores = cpu_count()
    if setting is None or setting == "auto":
        free = cores - os.getloadavg()[0]
        return max(1, min(cores, int(free + 0.5)))
    if isinstance(setting, int) and not isinstance(setting, bool) and setting >= 1:
        return setting
    raise ConfigError(f"num_threads must be a positive number or 'auto', not {setting!r}.")


def use_threads(setting: int | str | None = "auto") -> int:
    """Choose the thread count for this process's compute and apply it to torch; returns it."""
    global _threads
    _threads = pick_threads(setting)
    torch.set_num_threads(_threads)
    return _threads


def compute_threads() -> int:
    """The thread count chosen by :func:`use_threads` (torch's own until one was chosen)."""
    return _threads if _threads is not None else torch.get_num_threads()
