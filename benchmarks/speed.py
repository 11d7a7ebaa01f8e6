"""Speed of the real path, in one run: queries/s, training points/s, `map` and `mesh` CPU
seconds on a city, and the TSDF baselines' CPU seconds on the same scans.

    .venv/bin/python benchmarks/speed.py                       # simulates the `small` city
    .venv/bin/python benchmarks/speed.py --data DATA --eval    # + F-scores and mIoU
    .venv/bin/python benchmarks/speed.py --vdbfusion-python VENV/bin/python

VDBFusion needs Python 3.10 and numpy<2, so it runs in its own environment, never in panomap's
lock: ``python3.10 -m venv VENV && VENV/bin/pip install vdbfusion "numpy<2"``. It integrates the
same scans panomap reads (world points and sensor origins exported beforehand, not timed), with
0.1 m voxels and a 0.3 m truncation, then meshes.

Every stage runs as its own process, and its CPU is that child's user + system time
(``getrusage(RUSAGE_CHILDREN)``), which other jobs on a shared box disturb far less than the wall
time; so the ratios in the last column hold on a noisy machine. The load average at the start is
printed. Queries and training are measured in this process, the compiled kernels against the
pure-torch reference, interleaved.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# isort: off
import panomap  # noqa: F401  (first: importing it sets OMP_WAIT_POLICY before torch loads)
# isort: on
import numpy as np
import torch

PANOMAP = [sys.executable, "-m", "panomap.cli"]
# panomap's TSDF baseline (fuse + label + write the mesh), without its evaluation.
_TSDF = r"""
import sys
from pathlib import Path
from panomap.baseline.run import run_tsdf_baseline
from panomap.config import Config
from panomap.io import open_dataset
run_tsdf_baseline(open_dataset(sys.argv[1]), Config(), 0.1, Path(sys.argv[2]), None, False)
"""
_VDB = r"""
import sys, glob, numpy as np, vdbfusion
vol = vdbfusion.VDBVolume(voxel_size=0.1, sdf_trunc=0.3, space_carving=False)
for f in sorted(glob.glob(sys.argv[1] + "/*.npz")):
    d = np.load(f)
    vol.integrate(d["xyz"].astype(np.float64), d["origin"].astype(np.float64))
v, t = vol.extract_triangle_mesh(fill_holes=True, min_weight=0.0)
print(len(v), len(t))
"""


def child(argv: list[str], src: Path | None = None) -> dict:
    """Run a process; its CPU seconds (user + sys) and wall seconds. ``src``: run panomap from
    another checkout's sources instead (PYTHONPATH), to compare two versions in one run."""
    env = None if src is None else {**os.environ, "PYTHONPATH": str(Path(src).resolve())}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run(argv, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed:\n{res.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"cpu_s": cpu, "wall_s": wall, "stdout": res.stdout}


def export_scans(data: Path, out: Path, keyframes_only: bool) -> int:
    """World points and sensor origins of the scans panomap reads (its range limits and
    dynamic removal), one npz per scan, for VDBFusion."""
    from panomap.baseline.tsdf import keyframe_points
    from panomap.config import Config
    from panomap.io import open_dataset
    from panomap.scene.preprocess import keyframe_indices

    cfg = Config()
    ds = open_dataset(data)
    every = cfg.sampling.keyframe_every if keyframes_only else 1
    keys = keyframe_indices(len(ds), every, cfg.data.max_scans)
    out.mkdir(parents=True, exist_ok=True)
    for i in keys:
        scan = ds[i]
        pts, _ = keyframe_points(scan, cfg.data)
        world = pts.astype(np.float64) @ scan.pose[:3, :3].T + scan.pose[:3, 3]
        np.savez(out / f"{i:06d}.npz", xyz=world, origin=scan.pose[:3, 3])
    return len(keys)


def _variants(device: str) -> list[tuple[int, bool]]:
    """(threads, compiled kernels) to measure: on CUDA the torch encoding runs on the GPU."""
    return [(1, True)] if device == "cuda" else [(t, k) for t in (1, 2) for k in (True, False)]


def _label(what: str, device: str, threads: int, kernels: bool) -> str:
    if device == "cuda":
        return f"{what}, CUDA, torch encoding"
    return (f"{what}, {threads} thread{'s' * (threads > 1)}, "
            f"{'kernels' if kernels else 'torch reference'}")


def query_rates(run: Path, n: int = 1_000_000, device: str = "cpu") -> list[tuple[str, float]]:
    """SceneMap.sdf queries/s near the surface (map points + 5 cm noise), kernels vs reference,
    on one thread and two."""
    from panomap.device import use_threads
    from panomap.scene import SceneMap

    scene = SceneMap.load(run, device)
    xyz, _ = scene.map_points()
    rng = np.random.default_rng(0)
    pts = xyz[rng.integers(0, len(xyz), n)] + rng.normal(0, 0.05, (n, 3))
    rows = []
    for threads, kernels in _variants(device):
        use_threads(threads)
        scene.model.encoding.use_kernels = kernels
        scene.sdf(pts[:50_000])  # warm up (and compile the kernels once)
        t0, c0 = time.perf_counter(), time.process_time()
        scene.sdf(pts)
        rows.append((_label("SceneMap.sdf", device, threads, kernels),
                     n / (time.perf_counter() - t0), n / (time.process_time() - c0)))
    scene.model.encoding.use_kernels = True
    return rows


def train_rates(steps: int = 30, device: str = "cpu") -> list[tuple[str, float]]:
    """Surface points/s of full training steps (sampling, forward, backward, Adam) at the
    default preset's batch, ray samples included, on a synthetic 200k-point memory."""
    from panomap.config import Config
    from panomap.device import use_threads
    from panomap.scene.losses import scene_loss
    from panomap.scene.model import SceneModel
    from panomap.scene.normalize import Normalizer
    from panomap.scene.sampling import Pool, Sampler

    cfg = Config()
    rng = np.random.default_rng(0)
    n = 200_000
    xyz = np.c_[rng.uniform(-50, 50, (n, 2)), rng.uniform(0, 0.1, n)].astype(np.float32)
    box = rng.random(n) < 0.2
    xyz[box, 2] = rng.uniform(0, 2, box.sum())
    mem = {"xyz": xyz, "normal": np.tile(np.float32([0, 0, 1]), (n, 1)),
           "label": np.where(box, 1, 9).astype(np.uint8), "near_instance": box,
           "keyframe": np.zeros(n, np.int32),
           "origin": np.tile(np.float32([0, 0, 1.7]), (n, 1))}
    norm = Normalizer(np.array([-130.0, -130.0, -80.0]), np.array([130.0, 130.0, 80.0]))
    pool = Pool(mem, {k: v[:50_000] for k, v in mem.items()})
    sampler = Sampler(cfg.sampling, norm)
    lo, hi = norm.unit_box(np.array([-50, -50, 0]), np.array([50, 50, 3]))
    rows = []
    for threads, kernels in _variants(device):
        use_threads(threads)
        torch.manual_seed(0)
        model = SceneModel(cfg.model, norm.half_extent_m).to(device)
        model.encoding.use_kernels = kernels
        opt = torch.optim.Adam(model.parameters(), lr=cfg.train.learning_rate, fused=True)
        surf, spent, cpu = 0, 0.0, 0.0
        for i in range(steps + 2):  # two warm-up steps
            b = sampler.sample(pool, lo, hi, rng)
            t0, c0 = time.perf_counter(), time.process_time()
            t = [torch.from_numpy(x).to(device) for x in (b.surf_xyz, b.surf_normal,
                                                          b.surf_label, b.off_xyz, b.ray_xyz,
                                                          b.ray_target_m)]
            loss, _ = scene_loss(model, *t[:4], cfg.loss, t[4], t[5])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if device == "cuda":
                torch.cuda.synchronize()
            if i >= 2:
                spent += time.perf_counter() - t0
                cpu += time.process_time() - c0
                surf += len(b.surf_xyz)
        rows.append((_label("training (surface points)", device, threads, kernels),
                     surf / spent, surf / cpu))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, help="A scan folder (default: simulate `small`).")
    ap.add_argument("--work", type=Path, help="Where runs go (default: a temp folder).")
    ap.add_argument("--eval", action="store_true", help="Also score the mesh (F, mIoU).")
    ap.add_argument("--vdbfusion-python", help="A Python with vdbfusion (see the docstring).")
    ap.add_argument("--set", action="append", default=[], help="panomap --set for map and mesh")
    ap.add_argument("--device", default="cpu", help="cpu or cuda (map, mesh, queries, training)")
    ap.add_argument("--no-baselines", action="store_true", help="Skip the TSDF baselines.")
    ap.add_argument("--compare-src", type=Path,
                    help="Another checkout's src/ (an older version): its map and mesh too.")
    a = ap.parse_args()
    work = a.work or Path(tempfile.mkdtemp(prefix="panomap-speed-"))
    load = os.getloadavg()[0]
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {load:.1f}, "
          f"{os.cpu_count()} CPUs, torch {torch.__version__}", flush=True)
    data = a.data
    if data is None:
        data = work / "small"
        if not (data / "sequences").is_dir():
            child([*PANOMAP, "simulate", "--preset", "small", "--out", str(data)])
    sets = [x for s in a.set for x in ("--set", s)] + ["--device", a.device]
    run = work / "run"
    stages = {"map": child([*PANOMAP, "map", str(data), "--out", str(run), "--overwrite",
                            "-q", *sets]),
              "mesh": child([*PANOMAP, "mesh", str(run), "-q", *sets])}
    if a.compare_src is not None:
        old = work / "run_compare"
        stages["map (--compare-src)"] = child([*PANOMAP, "map", str(data), "--out", str(old),
                                               "--overwrite", "-q", *sets], a.compare_src)
        stages["mesh (--compare-src)"] = child([*PANOMAP, "mesh", str(old), "-q", *sets],
                                               a.compare_src)
    imports = child([sys.executable, "-c", "import panomap.cli, torch, open3d, numba"])
    if not a.no_baselines:
        stages["tsdf (Open3D, 0.1 m, keyframes)"] = child(
            [sys.executable, "-c", _TSDF, str(data), str(work / "tsdf.ply")])
    if a.vdbfusion_python and not a.no_baselines:
        for name, keyframes_only in (("all scans", False), ("keyframes", True)):
            scans = work / f"vdb_{name.replace(' ', '_')}"
            count = export_scans(data, scans, keyframes_only)
            stages[f"VDBFusion 0.1 m, {name} ({count})"] = child(
                [a.vdbfusion_python, "-c", _VDB, str(scans)])
    summary = json.loads((run / "map_summary.json").read_text())
    ref = next((v["cpu_s"] for k, v in stages.items() if k.startswith("VDBFusion 0.1 m, all")),
               stages.get("tsdf (Open3D, 0.1 m, keyframes)", stages["map"])["cpu_s"])
    print("\n| stage | CPU s | wall s | CPU / reference |\n|---|---:|---:|---:|")
    both = stages["map"]["cpu_s"] + stages["mesh"]["cpu_s"]
    for name, r in stages.items():
        print(f"| {name} | {r['cpu_s']:.1f} | {r['wall_s']:.1f} | {r['cpu_s'] / ref:.2f} |")
    print(f"| map + mesh | {both:.1f} | "
          f"{stages['map']['wall_s'] + stages['mesh']['wall_s']:.1f} | {both / ref:.2f} |")
    if a.compare_src is not None:
        old = [stages[f"{k} (--compare-src)"] for k in ("map", "mesh")]
        print(f"| map + mesh (--compare-src) | {old[0]['cpu_s'] + old[1]['cpu_s']:.1f} | "
              f"{old[0]['wall_s'] + old[1]['wall_s']:.1f} | "
              f"{(old[0]['cpu_s'] + old[1]['cpu_s']) / ref:.2f} |")
    print(f"| (of each command: starting Python and importing) | {imports['cpu_s']:.1f} | "
          f"{imports['wall_s']:.1f} | |")
    print(f"\nmap: {summary['keyframes']} keyframes, {summary['iterations']} steps on "
          f"{summary.get('threads', '?')} thread(s), {summary.get('surface_points_per_s', 0):,.0f}"
          " surface points/s", flush=True)
    print("\n| measurement | per wall second | per CPU second |\n|---|---:|---:|")
    for name, rate, per_cpu in query_rates(run, device=a.device) + train_rates(device=a.device):
        print(f"| {name} | {rate:,.0f} | {per_cpu:,.0f} |", flush=True)
    if a.eval:
        child([*PANOMAP, "eval", str(run), *sets])
        m = json.loads((run / "metrics.json").read_text())
        print(f"\nquality: {json.dumps(_quality(m))}")


def _quality(m: dict) -> dict:
    """The paper protocol's F at 0.1 / 0.2 m and at its own threshold (0.5 m), and mIoU."""
    paper = m.get("paper") or {}
    out = {f"F@{k}": v["fscore"] for k, v in paper.get("by_threshold", {}).items()}
    out[f"F@{m.get('threshold_m', 0.5):g}"] = paper.get("fscore")
    return out | {"mIoU": (m.get("semantic") or {}).get("miou")}


if __name__ == "__main__":
    main()
