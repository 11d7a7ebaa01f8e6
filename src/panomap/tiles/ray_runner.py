"""Tiles as Ray tasks: a local Ray instance by default, or an existing cluster by address.

Ray is an optional extra (``pip install 'panomap[ray]'``); nothing else in panomap imports it.
A task whose worker process dies (killed, out of memory, a lost node) is retried by Ray up to
``max_retries`` times, and the retry resumes the tile from its last checkpoint in the tile
folder. Errors raised by the task itself (bad data) are not retried: they stop the map with
their one sentence. On a cluster every node must see the data and the tile storage at the same
paths (a shared filesystem) and have panomap installed.
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Callable, Sequence
from pathlib import Path

from panomap.errors import ConfigError, DataError, PanomapError
from panomap.tiles.train import TileJob, train_tile

RAY_EXTRA = "--workers trains tiles as Ray tasks and needs Ray: install panomap[ray] " \
            "(pip install 'panomap[ray]'), or drop --workers to train them one by one."


def import_ray():
    """``ray``, or the one sentence naming the extra."""
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_EXTRA) from None
    return ray


def run_on_ray(
    jobs: Sequence[TileJob], workers: int, on_done: Callable[[TileJob, dict], None],
    address: str | None = None, max_retries: int = 3,
    train_fn: Callable[[TileJob], dict] = train_tile, progress: bool = True,
) -> None:
    """Run ``train_fn(job)`` for every job, at most ``workers`` at a time; ``on_done`` is called
    in this process as each one finishes (in completion order)."""
    from tqdm import tqdm

    ray = import_ray()
    started = not ray.is_initialized()
    if started:
        if address is None:
            _start_local(ray, workers)
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(train_fn)
        refs = {task.remote(job): job for job in submission_order(jobs)}
        pending = list(refs)
        with tqdm(total=len(jobs), desc=f"tiles on {workers} Ray workers", unit="tile",
                  disable=not progress, dynamic_ncols=True) as bar:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    on_done(refs[ref], _result(ray, ref, refs[ref], max_retries))
                    bar.update(1)
    finally:
        if started:
            ray.shutdown()


def submission_order(jobs: Sequence[TileJob]) -> list[TileJob]:
    """The jobs, the most keyframes first. The map ends when its last tile does; started in
    drive order, a long tile that comes last keeps one worker busy while the others idle, and
    the longest-first order bounds that tail by the shortest tiles (LPT scheduling)."""
    return sorted(jobs, key=lambda job: len(job.keyframes), reverse=True)


def _start_local(ray, workers: int, attempts: int = 2) -> None:
    """A local Ray instance with ``workers`` CPUs. On a loaded machine its raylet can give up
    waiting (15 s) for the agent processes it starts to import Ray and report their ports; a
    second try finds those imports in the page cache. A failed start leaves the processes Ray
    launched for it running, so they are ended (by their ids: only this process's children
    that appeared during the attempt)."""
    for attempt in range(1, attempts + 1):
        before = _children()
        try:
            # A small object store: tasks exchange only job descriptions and summaries. Ray
            # starts its workers 15 nice levels below the driver, which suits a cluster's
            # background jobs, but here the tiles are the job: on a busy machine they got ~5 %
            # of a core. Worker niceness 0 gives them the driver's own priority.
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                     object_store_memory=100 * 2**20, configure_logging=False,
                     _system_config={"worker_niceness": 0})
            return
        except Exception as err:  # Ray raises a bare Exception for a node that timed out
            ray.shutdown()
            for pid in _children() - before:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            if attempt == attempts:
                raise DataError(f"a local Ray instance did not start in {attempts} tries "
                                f"({str(err).splitlines()[0]}).") from None


def _children() -> set[int]:
    """Ids of this process's direct children (Linux /proc)."""
    me, out = os.getpid(), set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == me:
            out.add(int(stat.parent.name))
    return out


def _result(ray, ref, job: TileJob, max_retries: int) -> dict:
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:
        cause = getattr(err, "cause", None)
        if isinstance(cause, PanomapError):
            raise type(cause)(str(cause)) from None
        raise
    except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
            ray.exceptions.OutOfMemoryError):
        raise DataError(f"tile {job.tid}: its Ray worker died {max_retries + 1} times; the "
                        "finished tiles are kept, continue with --resume.") from None
