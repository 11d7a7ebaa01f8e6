"""Ctrl-C while training: finish the step (or keyframe) at hand, checkpoint, then stop.

Without this a Ctrl-C lost everything since the last periodic checkpoint (up to 80 iterations
of the final pass) and printed nothing. The first SIGINT only sets a flag that the trainer
reads between steps, so the checkpoint it then writes is one the uninterrupted run passes
through too, and a resume continues bit for bit. A second SIGINT stops at once, as before.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from panomap.errors import Interrupted

__all__ = ["Interrupted", "StopFlag", "stop_on_sigint"]


class StopFlag:
    """Whether a stop was asked for; falsy until the first Ctrl-C."""

    def __init__(self) -> None:
        self.requested = False

    def __bool__(self) -> bool:
        return self.requested


@contextmanager
def stop_on_sigint() -> Iterator[StopFlag]:
    """While the block runs, the first Ctrl-C sets the flag it yields (and says so); the next
    one raises KeyboardInterrupt. Off the main thread no handler can be set: the flag stays
    down and Ctrl-C behaves as Python's default."""
    flag = StopFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def ask(signum, frame) -> None:
        flag.requested = True
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("\nCtrl-C: finishing this keyframe (or final-pass step), then checkpointing; "
              "Ctrl-C again stops at once.", file=sys.stderr, flush=True)

    old = signal.signal(signal.SIGINT, ask)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, old)
