"""Candidate CPU backends for the hash-grid encoding, side by side: the pure-torch reference,
the project's numba kernels, torch.compile of the reference, NVIDIA Warp and a torch C++/OpenMP
extension. Forward queries/s (no grad) and one encoding "training step" (forward + backward to
the table with a random upstream gradient), on 1 and 2 threads, plus first-call/build seconds.

    cd /work/main && .venv/bin/python benchmarks/hash_grid_backends.py [--points N] [--repeats R]

Warp is not a project dependency; it runs from a scratch venv (``--warp-python``), made with
``python3.11 -m venv /work/warpenv && /work/warpenv/bin/pip install warp-lang numpy``, in a
worker process fed through .npy files. The C++ extension needs g++ and ninja on the machine.
Preset: ``Config().model``'s grid on a 100 m half extent; points near a street surface.
Candidates are timed interleaved (A, B, C, ... then again) and the median of ``--repeats`` is
kept, because other jobs share this 2-core box; on 1 thread the cell also gives the rate by
process (CPU) time, which load on the other core barely moves. Errors are max|x - ref| / max|ref|
of the forward and of the table gradient; a backend over 1e-5 is not timed.
"""

from __future__ import annotations

import argparse
import datetime
import json
import logging
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch.utils.cpp_extension import load_inline

from panomap.config import Config
from panomap.device import use_threads
from panomap.scene.hash_grid import HashGridEncoding

HALF_EXTENT_M = 100.0
MIN_MEASURE_S = 0.4  # calls per measurement are chosen so one measurement lasts about this

# Warp worker: same corner order, float32 arithmetic and hash as the reference (the hash in
# uint32, which leaves the bits under the 2^16 mask as int64 does). An explicit adjoint kernel
# with atomic adds: a first try with wp.Tape's generated adjoint ran 8x slower than the forward
# on this box (this kernel: ~3x). Two features per level, as the default preset.
WARP_WORKER = Path(__file__).with_name("hash_grid_backends") / "warp_worker.py"

# C++/OpenMP: the forward splits the points; the backward splits the levels over the threads,
# so each thread scatters into its own rows of the gradient and needs no atomics.
CPP_SRC = Path(__file__).with_name("hash_grid_backends") / "extension.cpp"

# Cold numba compile in a fresh process with an empty cache dir (the in-process first call
# reads the on-disk cache that earlier runs left, which a new user would not have).
NUMBA_COLD = """import time, torch; from panomap.scene.hash_grid import HashGridEncoding as H
enc, p, t0 = H(100.0, 10, 3.2, 0.1, 16, 2), torch.rand(4096, 3) * 2 - 1, time.perf_counter()
enc(p).sum().backward(); print(time.perf_counter() - t0)"""


class Candidate:
    """One backend: its timed calls, keyed (kind, threads), run here or in a worker process."""

    def __init__(self, name: str, first: str, install: str, gpu: str,
                 fns: dict[tuple[str, int], Callable[[], np.ndarray]] | None = None,
                 proc: subprocess.Popen | None = None, note: str = "") -> None:
        self.name, self.first, self.install, self.gpu = name, first, install, gpu
        self.fns, self.proc, self.note, self.err = fns or {}, proc, note, "-"
        self.jobs = sorted(self.fns) if proc is None else [("fwd", 1), ("step", 1)]
        self.times: dict[tuple[str, int], list[tuple[float, float]]] = {}

    def measure(self, kind: str, threads: int, calls: int) -> tuple[float, float]:
        """(wall, process) seconds of ``calls`` calls."""
        if self.proc is not None:
            assert self.proc.stdin is not None
            self.proc.stdin.write(f"{kind} {calls}\n")
            self.proc.stdin.flush()
            r = json_line(self.proc)
            return r["wall"], r["cpu"]
        use_threads(threads)  # torch's intra-op threads and the numba pool
        fn = self.fns[(kind, threads)]
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(calls):
            fn()
        return time.perf_counter() - w0, time.process_time() - c0


def json_line(proc: subprocess.Popen) -> dict[str, float]:
    """The worker's next JSON line, skipping Warp's banner (printed even when quiet)."""
    assert proc.stdout is not None
    while not (line := proc.stdout.readline()).startswith("{"):
        if not line:
            raise ValueError("the Warp worker exited")
    return json.loads(line)


def rel_err(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(x - ref).max() / np.abs(ref).max())


def seconds(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def dir_mb(*paths: Path) -> float:
    return sum(f.stat().st_size for d in paths for f in d.rglob("*") if f.is_file()) / 1e6


def rate(q: float) -> str:
    return f"{q / 1e6:.2f} M" if q >= 1e6 else f"{q / 1e3:.0f} k"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=32768)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--warp-python", default="/work/warpenv/bin/python")
    a = ap.parse_args()
    load0 = os.getloadavg()
    print(f"load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}", flush=True)
    tmp = Path(tempfile.mkdtemp(prefix="hash-grid-backends-"))
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(tmp / "inductor")  # cold compile, as a new user
    torch._logging.set_logs(dynamo=logging.ERROR)  # graph-break warnings would bury the table
    use_threads(1)
    m = Config().model
    enc = HashGridEncoding(HALF_EXTENT_M, m.grid_levels, m.grid_coarsest_cell_m,
                           m.grid_finest_cell_m, m.grid_log2_table_size, m.grid_features_per_level)
    rng = np.random.default_rng(0)
    n, table, ts = a.points, enc.table, (1, 2)
    p_np = np.c_[rng.uniform(-50, 50, (n, 2)), rng.uniform(0, 2, n)] / HALF_EXTENT_M
    p = torch.from_numpy(p_np.astype(np.float32))
    g = torch.from_numpy(rng.standard_normal((n, enc.out_dim)).astype(np.float32))

    def call(kind: str, f: Callable[[torch.Tensor], torch.Tensor]) -> Callable[[], np.ndarray]:
        """A forward without grad, or a step: forward, then backward of g into the table."""
        def fwd() -> np.ndarray:
            with torch.no_grad():
                return f(p).numpy()

        def step() -> np.ndarray:
            table.grad = None
            f(p).backward(g)
            return table.grad.numpy()  # type: ignore[union-attr]
        return fwd if kind == "fwd" else step

    def calls(make: Callable[[str, int], Callable[[torch.Tensor], torch.Tensor]]
              ) -> dict[tuple[str, int], Callable[[], np.ndarray]]:
        return {(k, t): call(k, make(k, t)) for k in ("fwd", "step") for t in ts}

    ref_out, ref_grad = call("fwd", enc.reference)(), call("step", enc.reference)()
    cands = [Candidate("torch reference", f"{seconds(call('fwd', enc.reference)):.2f} (eager)",
                       "none (torch)", "yes (any torch device)", calls(lambda k, t: enc.reference))]

    # numba: the project's kernels (enc.forward takes them for float32 CPU points without grad).
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "numba"))
    cold = float(subprocess.run([sys.executable, "-c", NUMBA_COLD], env=env, check=True,
                                capture_output=True, text=True).stdout.split()[-1])
    warm = seconds(call("step", enc.forward))
    site = Path(np.__file__).parents[1]
    mb = dir_mb(site / "numba", site / "llvmlite")
    cands.append(Candidate("numba (project kernels)", f"{cold:.1f} cold JIT, {warm:.2f} cached",
                           f"in lock (numba+llvmlite {mb:.0f} MB installed)",
                           "no (numba.cuda = a second kernel)",
                           calls(lambda k, t: enc.forward)))

    # torch.compile, twice. As is, int()/bool() of the resolution/dense buffers break the graph
    # in the level loop and dynamo runs most of the reference eagerly; "fullgraph" runs the same
    # reference code on a stand-in whose per-level constants are Python values, so no breaks.
    # Dynamo caches graphs on a function's code object and does not guard on the thread count
    # that inductor bakes into its C++ kernels, so each (kind, threads) compiles its own copy of
    # the wrapper (own code object) under its own thread count.
    static = types.SimpleNamespace(
        levels=enc.levels, features=enc.features, table_size=enc.table_size, table=table,
        resolution=[int(r) for r in enc._res_np], dense=[bool(d) for d in enc._dense_np])
    static.corner_index = lambda ijk, level: HashGridEncoding.corner_index(static, ijk, level)

    def compiled(obj: object, full: bool, tag: str) -> Callable[[torch.Tensor], torch.Tensor]:
        def ref(x: torch.Tensor) -> torch.Tensor:
            return HashGridEncoding.reference(obj, x)  # type: ignore[arg-type]
        code = ref.__code__.replace(co_name=f"ref_{tag}")
        f = types.FunctionType(code, ref.__globals__, code.co_name, None, ref.__closure__)
        return torch.compile(f, fullgraph=full)

    for label, obj, full in (("as is", enc, False), ("fullgraph", static, True)):
        name = f"torch.compile ({label})"
        tc = calls(lambda k, t, o=obj, fg=full: compiled(o, fg, f"{fg}{k}{t}"))
        try:
            firsts = {}
            for k, t in tc:
                use_threads(t)
                firsts[(k, t)] = seconds(tc[(k, t)])
            cands.append(Candidate(name, f"{firsts[('fwd', 1)]:.1f} fwd, {firsts[('step', 1)]:.1f}"
                                   " fwd+bwd", "none (torch); g++ at run time", "yes (Triton)", tc))
        except Exception as e:  # a compile failure is a result, not a crash of the benchmark
            cands.append(Candidate(name, "-", "none (torch)", "yes (Triton)",
                                   note=f"failed: {type(e).__name__}"))
    use_threads(1)

    # C++/OpenMP extension, built into a fresh directory so the build seconds are a cold build;
    # -march=native because it is built on the user's machine, as numba compiles for the host.
    t0 = time.perf_counter()
    (tmp / "cpp").mkdir()
    ext = load_inline("hash_grid_cpp", CPP_SRC.read_text(), functions=["encode", "table_grad"],
                      extra_cflags=["-O3", "-march=native", "-fopenmp"], extra_ldflags=["-fopenmp"],
                      build_directory=str(tmp / "cpp"))
    t_cpp = time.perf_counter() - t0
    res = torch.from_numpy(enc._res_np.astype(np.int64))
    dense = torch.from_numpy(enc._dense_np.astype(np.uint8))
    mask = enc.table_size - 1

    class CppFn(torch.autograd.Function):
        @staticmethod
        def forward(ctx, x: torch.Tensor, tab: torch.Tensor, nt: int) -> torch.Tensor:
            ctx.save_for_backward(x)
            ctx.nt = nt
            return ext.encode(x, tab.detach(), res, dense, mask, nt)

        @staticmethod
        def backward(ctx, go: torch.Tensor) -> tuple[None, torch.Tensor, None]:
            (x,) = ctx.saved_tensors
            return None, ext.table_grad(x, go.contiguous(), res, dense, mask, enc.features,
                                        ctx.nt), None

    cands.append(Candidate("C++/OpenMP extension", f"{t_cpp:.0f} build (g++, ninja)",
                           "none; g++ + ninja on the user's machine", "no (needs a .cu twin)",
                           calls(lambda k, t: lambda x: CppFn.apply(x, table, t))))
    checks = {c.name: (c.fns[("fwd", 1)](), c.fns[("step", 1)]()) for c in cands if c.fns}

    # Warp: a worker in the scratch venv reads the same table, points and gradient from .npy.
    name, gpu = "NVIDIA Warp (CPU)", "yes (same kernel, CUDA)"
    try:
        for k, v in {"p": p.numpy(), "table": table.detach().numpy(), "g": g.numpy(),
                     "res": enc._res_np, "dense": enc._dense_np}.items():
            np.save(tmp / f"{k}.npy", v)
        # Warp reads its kernels from a source file: a copy beside the inputs
        (tmp / "warp_worker.py").write_text(WARP_WORKER.read_text())
        proc = subprocess.Popen([a.warp_python, str(tmp / "warp_worker.py"), str(tmp)],
                                env=dict(os.environ, CUDA_VISIBLE_DEVICES=""), text=True,
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL)
        t_warp = json_line(proc)["first_s"]
        pip = subprocess.run([str(Path(a.warp_python).parent / "pip"), "download", "--no-deps",
                              "--only-binary=:all:", "-q", "-d", str(tmp / "whl"), "warp-lang"],
                             capture_output=True, check=False)
        wheel = f"{dir_mb(tmp / 'whl'):.0f} MB wheel" if pip.returncode == 0 else "wheel: ?"
        cands.append(Candidate(name, f"{t_warp:.1f} (init + kernel compile)",
                               f"warp-lang {wheel}", gpu, proc=proc,
                               note="n/a: CPU launches run serially"))
        checks[name] = (np.load(tmp / "out.npy"), np.load(tmp / "grad.npy"))
    except (OSError, ValueError, AssertionError) as e:  # no scratch venv, or the worker died
        cands.append(Candidate(name, "-", "warp-lang (scratch venv)", gpu,
                               note=f"failed: {type(e).__name__}: {e}"[:80]))

    # Correctness before speed: a wrong kernel must not be fast by accident.
    for c in cands:
        if c.name in checks:
            fe, ge = rel_err(checks[c.name][0], ref_out), rel_err(checks[c.name][1], ref_grad)
            c.err = f"{fe:.1e} (table grad {ge:.1e})"
            if max(fe, ge) > 1e-5:
                c.jobs, c.note = [], f"WRONG (rel. error {max(fe, ge):.1e}), not timed"

    # Interleaved timing: a warm-up sizes each measurement to ~MIN_MEASURE_S, then rounds of
    # every (backend, kind, threads) in turn, so a load change hits all of them alike.
    jobs = [(c, k, t) for c in cands for k, t in c.jobs]
    reps = {(c.name, k, t): max(1, math.ceil(MIN_MEASURE_S / max(c.measure(k, t, 1)[0], 1e-6)))
            for c, k, t in jobs}
    for _ in range(a.repeats):
        for c, k, t in jobs:
            r = reps[(c.name, k, t)]
            wall, cpu = c.measure(k, t, r)
            c.times.setdefault((k, t), []).append((wall / r, cpu / r))
    load1 = os.getloadavg()

    def cell(c: Candidate, k: str, t: int) -> str:
        if (k, t) not in c.times:
            return c.note or "n/a"
        text = rate(n / statistics.median(w for w, _ in c.times[(k, t)]))
        if t == 1:  # process time means something only when one thread does all the work
            text += f" (CPU time: {rate(n / statistics.median(u for _, u in c.times[(k, t)]))})"
        return text

    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"\n{now}, 2-core AMD EPYC dev box, no GPU; load average (1/5/15 min) at start "
          f"{load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, at end {load1[0]:.2f}/{load1[1]:.2f}/"
          f"{load1[2]:.2f}; {n} points/call, median of {a.repeats}; torch {torch.__version__}\n")
    print("| backend | forward queries/s (1 thread) | forward (2 threads) | fwd+bwd queries/s "
          "(1 thread) | fwd+bwd (2 threads) | first call / build s | install cost | "
          "GPU support | max rel. error vs reference |")
    print("|" + "---|" * 9)
    for c in cands:
        print(f"| {c.name} | {cell(c, 'fwd', 1)} | {cell(c, 'fwd', 2)} | {cell(c, 'step', 1)} | "
              f"{cell(c, 'step', 2)} | {c.first} | {c.install} | {c.gpu} | {c.err} |")
        if c.proc is not None and c.proc.stdin is not None:
            c.proc.stdin.close()  # the worker's loop ends at end of input
            c.proc.wait()
    shutil.rmtree(tmp, ignore_errors=True)  # compile caches, .npy files, the wheel


if __name__ == "__main__":
    main()
