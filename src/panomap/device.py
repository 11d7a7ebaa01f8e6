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
    1-minute load average leaves free, at least one: two threads win on an idle 2-core box and
    lose when another job holds a core, because a thread that waits for a busy core stalls the
    others at every synchronisation (benchmarks/speed.py measures both)."""
    cores = cpu_count()
    if setting is None or setting == "auto":
        free = cores - os.getloadavg()[0]
        return max(1, min(cores, int(free + 0.5)))
    if isinstance(setting, int) and not isinstance(setting, bool) and setting >= 1:
        return setting
    raise ConfigError(f"num_threads must be a positive number or 'auto', not {setting!r}.")


def use_threads(setting: int | str | None = "auto") -> int:
    """Choose the thread count for this process's compute and apply it to torch; returns it.
    Also keeps freed memory in the process (:func:`keep_freed_memory`)."""
    global _threads
    keep_freed_memory()
    _threads = pick_threads(setting)
    torch.set_num_threads(_threads)
    return _threads


_ALLOCATOR_SET = False
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3  # glibc's mallopt parameters


def keep_freed_memory() -> None:
    """Tell glibc's malloc to reuse freed blocks instead of handing them back to the kernel.

    A training step allocates and frees a dozen activation tensors of several MB; by default
    glibc maps each one fresh (mmap above its threshold) and unmaps it on free, so every step
    page-faults those zeroed pages again. Keeping them (256 MB mmap threshold and top pad, 1 GB
    trim threshold) halves the page faults of `map` (docs/benchmarks-log/speed.md). Peak memory
    is unchanged; memory freed after a peak stays with the process until it exits. No-op where
    the C library is not glibc."""
    global _ALLOCATOR_SET
    if _ALLOCATOR_SET:
        return
    _ALLOCATOR_SET = True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return
    for param, value in ((_M_MMAP_THRESHOLD, 256 << 20), (_M_TOP_PAD, 256 << 20),
                         (_M_TRIM_THRESHOLD, 1 << 30)):
        mallopt(param, value)


def compute_threads() -> int:
    """The thread count chosen by :func:`use_threads` (torch's own until one was chosen)."""
    return _threads if _threads is not None else torch.get_num_threads()
