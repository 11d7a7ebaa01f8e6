"""The hash-grid encoding compiled for the CPU with numba: forward and table gradient in one pass
each, with no (N, 8, 3) intermediates, no int64 index tensors and no per-level Python loop.

The kernels compute exactly what :class:`panomap.scene.hash_grid.HashGridEncoding`'s pure-torch
``reference`` does (same float32 arithmetic, same corner order, same hash), which stays as the
reference and the CUDA path; ``tests/test_grid_kernels.py`` compares the two.

Threads: the kernels release the GIL (``nogil``) and this module splits a call into one slice
per thread of a small pool whose size is :func:`panomap.device.compute_threads`. A pool of our
own, rather than numba's ``parallel=True``, because its threads sleep when idle instead of
spinning on a busy core, and because concurrent callers (the viewer serves requests in threads)
are safe with it. The forward splits the points; the backward splits the levels, so every
thread scatters into its own rows of the table gradient and no update races another.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
import torch

from panomap.device import compute_threads

# instant-NGP's spatial-hash primes, as in hash_grid.py.
_P1, _P2 = 2_654_435_761, 805_459_861
# Below this many points one thread does the whole call: a pool hand-off costs tens of µs.
_MIN_ROWS_PER_THREAD = 4096


@numba.njit(nogil=True, cache=True, inline="always")
def _cell(v: float, scale: np.float32, r: int):
    """Cell index and the weight of the far corner along one axis (float32, as torch)."""
    x = v * scale
    lo = np.floor(x)
    if lo > r - 1:  # the far face stays in the last cell
        lo = np.float32(r - 1)
    return int(lo), np.float32(x - lo)


@numba.njit(nogil=True, cache=True, inline="always")
def _corners(px, py, pz, r, dense, mask, rows, weights):
    """The 8 corner rows (within the level) and trilinear weights of one point on one level, in
    the reference's corner order (x slowest, z fastest) and product order ((wx * wy) * wz)."""
    scale = np.float32(0.5 * r)
    ix, wx = _cell(px, scale, r)
    iy, wy = _cell(py, scale, r)
    iz, wz = _cell(pz, scale, r)
    one = np.float32(1.0)
    if dense:
        r1 = r + 1
        y0, y1 = r1 * iy, r1 * (iy + 1)
        z0, z1 = r1 * r1 * iz, r1 * r1 * (iz + 1)
        rows[0], rows[1], rows[2], rows[3] = ix + y0 + z0, ix + y0 + z1, ix + y1 + z0, ix + y1 + z1
    else:
        y0, y1 = iy * _P1, (iy + 1) * _P1
        z0, z1 = iz * _P2, (iz + 1) * _P2
        rows[0], rows[1] = (ix ^ y0 ^ z0) & mask, (ix ^ y0 ^ z1) & mask
        rows[2], rows[3] = (ix ^ y1 ^ z0) & mask, (ix ^ y1 ^ z1) & mask
    jx = ix + 1
    if dense:
        rows[4], rows[5] = jx + y0 + z0, jx + y0 + z1
        rows[6], rows[7] = jx + y1 + z0, jx + y1 + z1
    else:
        rows[4], rows[5] = (jx ^ y0 ^ z0) & mask, (jx ^ y0 ^ z1) & mask
        rows[6], rows[7] = (jx ^ y1 ^ z0) & mask, (jx ^ y1 ^ z1) & mask
    ux, uy, uz = one - wx, one - wy, one - wz
    a, b, c, d = ux * uy, ux * wy, wx * uy, wx * wy
    weights[0], weights[1], weights[2], weights[3] = a * uz, a * wz, b * uz, b * wz
    weights[4], weights[5], weights[6], weights[7] = c * uz, c * wz, d * uz, d * wz


@numba.njit(nogil=True, cache=True, boundscheck=False)
def encode_rows(p, table, res, dense, mask, out, start, stop):  # pragma: no cover - compiled
    """out[start:stop] = the encoding of p[start:stop].

    Levels outside, points inside: one level's rows (512 kB at the default table size) stay in
    the core's L2 cache for the whole slice, where a point-by-point order touched all levels'
    5 MB for every point (faster on this CPU: benchmarks/hash_grid_backends.py)."""
    levels, feats = res.shape[0], table.shape[1]
    size = mask + 1
    one = np.float32(1.0)
    rows = np.empty(8, np.int64)
    weights = np.empty(8, np.float32)
    for lev in range(levels):
        r, d = res[lev], dense[lev]
        base, col = lev * size, lev * feats
        for i in range(start, stop):
            px = min(max(p[i, 0], -one), one) + one
            py = min(max(p[i, 1], -one), one) + one
            pz = min(max(p[i, 2], -one), one) + one
            _corners(px, py, pz, r, d, mask, rows, weights)
            if feats == 2:  # the default preset: two running sums in registers
                f0 = np.float32(0.0)
                f1 = np.float32(0.0)
                for c in range(8):
                    row = base + rows[c]
                    f0 += weights[c] * table[row, 0]
                    f1 += weights[c] * table[row, 1]
                out[i, col], out[i, col + 1] = f0, f1
            else:
                for f in range(feats):
                    acc = np.float32(0.0)
                    for c in range(8):
                        acc += weights[c] * table[base + rows[c], f]
                    out[i, col + f] = acc


@numba.njit(nogil=True, cache=True, boundscheck=False)
def table_grad_levels(p, grad_out, res, dense, mask, grad_table, levels_todo
                      ):  # pragma: no cover - compiled
    """grad_table[rows of each level in levels_todo] += the encoding's transpose of grad_out."""
    n, feats = p.shape[0], grad_table.shape[1]
    size = mask + 1
    one = np.float32(1.0)
    rows = np.empty(8, np.int64)
    weights = np.empty(8, np.float32)
    for lev in levels_todo:
        r, d = res[lev], dense[lev]
        base, col = lev * size, lev * feats
        for i in range(n):
            px = min(max(p[i, 0], -one), one) + one
            py = min(max(p[i, 1], -one), one) + one
            pz = min(max(p[i, 2], -one), one) + one
            _corners(px, py, pz, r, d, mask, rows, weights)
            if feats == 2:  # both features of a row in one visit
                g0, g1 = grad_out[i, col], grad_out[i, col + 1]
                for c in range(8):
                    row = base + rows[c]
                    grad_table[row, 0] += weights[c] * g0
                    grad_table[row, 1] += weights[c] * g1
            else:
                for f in range(feats):
                    g = grad_out[i, col + f]
                    for c in range(8):
                        grad_table[base + rows[c], f] += weights[c] * g


_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_lock = threading.Lock()


def _forget_pool() -> None:
    """In a forked child the pool's threads do not exist: a new one is made on the next call."""
    global _pool, _pool_size, _pool_lock
    _pool, _pool_size, _pool_lock = None, 0, threading.Lock()


os.register_at_fork(after_in_child=_forget_pool)


def _executor(threads: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _pool_lock:
        if _pool is None or _pool_size != threads:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool, _pool_size = ThreadPoolExecutor(threads, "panomap-grid"), threads
        return _pool


def _run(jobs: list) -> None:
    """Run (fn, args) jobs: the first on this thread, the rest on the pool."""
    if len(jobs) == 1:
        fn, args = jobs[0]
        fn(*args)
        return
    futures = [_executor(len(jobs) - 1).submit(fn, *args) for fn, args in jobs[1:]]
    fn, args = jobs[0]
    fn(*args)
    for f in futures:
        f.result()


def encode(p: np.ndarray, table: np.ndarray, res: np.ndarray, dense: np.ndarray,
           mask: int) -> np.ndarray:
    """(N, levels * features) float32 features of the (N, 3) float32 unit-cube points ``p``."""
    n = len(p)
    out = np.empty((n, len(res) * table.shape[1]), np.float32)
    threads = max(1, min(compute_threads(), n // _MIN_ROWS_PER_THREAD))
    bounds = np.linspace(0, n, threads + 1).astype(np.int64)
    _run([(encode_rows, (p, table, res, dense, mask, out, int(bounds[t]), int(bounds[t + 1])))
          for t in range(threads)])
    return out


def table_grad(p: np.ndarray, grad_out: np.ndarray, res: np.ndarray, dense: np.ndarray,
               mask: int, table_shape: tuple[int, int]) -> np.ndarray:
    """The gradient of sum(grad_out * encode(p)) w.r.t. the table, dense (rows, features)."""
    grad = np.zeros(table_shape, np.float32)
    levels = len(res)
    threads = max(1, min(compute_threads(), levels, len(p) // _MIN_ROWS_PER_THREAD or 1))
    _run([(table_grad_levels, (p, grad_out, res, dense, mask, grad,
                               np.arange(t, levels, threads, dtype=np.int64)))
          for t in range(threads)])
    return grad


class HashGridFunction(torch.autograd.Function):
    """The compiled encoding as an autograd op: gradient into the table only (the points are
    samples, never optimised; an analytic input gradient uses the torch reference instead)."""

    @staticmethod
    def forward(ctx, p: torch.Tensor, table: torch.Tensor, res: np.ndarray, dense: np.ndarray,
                mask: int) -> torch.Tensor:
        p_np = p.detach().contiguous().numpy()
        out = encode(p_np, table.detach().numpy(), res, dense, mask)
        ctx.save_for_backward(p)
        ctx.grid = (res, dense, mask, tuple(table.shape))
        return torch.from_numpy(out)

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        (p,) = ctx.saved_tensors
        res, dense, mask, shape = ctx.grid
        grad = table_grad(p.detach().contiguous().numpy(),
                          grad_out.detach().contiguous().float().numpy(), res, dense, mask, shape)
        return None, torch.from_numpy(grad), None, None, None
