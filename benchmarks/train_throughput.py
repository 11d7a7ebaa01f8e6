"""Training throughput of the scene model: points/s and s/iteration for config presets.

    .venv/bin/python benchmarks/train_throughput.py --configs paper cpu [--iterations 3]
    .venv/bin/python benchmarks/train_throughput.py --configs paper \
        --set loss.eikonal_points_per_iter=14000

CPU s/iteration is the process's CPU time (time.process_time), which other jobs on a shared
machine disturb far less than the wall time; compare ratios within one run.
Each iteration is a full training step (sampling, forward, double backward for the eikonal and
normal terms, Adam) on a synthetic replay memory of 200k surface points (a 100 m x 100 m ground
with 40 boxes), so the figures are the model's cost and do not depend on a dataset.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from panomap.config import Config, config_from_dict, load_config
from panomap.device import pick_device
from panomap.scene.losses import scene_loss
from panomap.scene.model import SceneModel, model_bytes
from panomap.scene.normalize import Normalizer
from panomap.scene.sampling import Pool, Sampler


def synthetic_memory(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    xyz = np.c_[rng.uniform(-50, 50, (n, 2)), np.zeros(n)]
    box = rng.random(n) < 0.2
    xyz[box, 2] = rng.uniform(0, 2, box.sum())
    normal = np.tile([0.0, 0.0, 1.0], (n, 1))
    label = np.where(box, 1, 9).astype(np.uint8)
    return {"xyz": xyz.astype(np.float32), "normal": normal.astype(np.float32), "label": label,
            "near_instance": box, "keyframe": np.zeros(n, np.int32)}


def override(cfg: Config, assignments: list[str]) -> Config:
    data = cfg.model_dump(mode="json")
    for a in assignments:
        key, value = a.split("=", 1)
        section, field = key.split(".")
        data[section][field] = None if value == "null" else type_of(value)
    return config_from_dict(data, source="--set")


def type_of(value: str):
    for cast in (int, float):
        try:
            return cast(value)
        except ValueError:
            pass
    return value


def measure(cfg: Config, iterations: int, threads: int, device: str) -> dict:
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    norm = Normalizer(np.array([-130.0, -130.0, -80.0]), np.array([130.0, 130.0, 80.0]))
    dev = pick_device(device)
    model = SceneModel(cfg.model, norm.half_extent_m).to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.train.learning_rate)
    mem = synthetic_memory(200_000, rng)
    pool = Pool(mem, {k: v[:50_000] for k, v in mem.items()})
    sampler = Sampler(cfg.sampling, norm)
    lo, hi = norm.unit_box(np.array([-50, -50, 0]), np.array([50, 50, 3]))
    times, cpu_times, points = [], [], 0
    for i in range(iterations + 1):  # the first iteration warms up and is not counted
        t0, c0 = time.perf_counter(), time.process_time()
        b = sampler.sample(pool, lo, hi, rng)
        t = [torch.from_numpy(x).to(dev) for x in (b.surf_xyz, b.surf_normal, b.surf_label,
                                                     b.off_xyz)]
        loss, _ = scene_loss(model, *t, cfg.loss)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if i:
            times.append(time.perf_counter() - t0)
            cpu_times.append(time.process_time() - c0)
            points += len(b.surf_xyz) + len(b.off_xyz)
    s_per_iter = float(np.median(times))
    return {"points_per_iter": points // iterations, "s_per_iter": s_per_iter,
            "cpu_s_per_iter": float(np.median(cpu_times)),
            "points_per_s": points / float(np.sum(times)), "model_bytes": model_bytes(model)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", nargs="+", default=["paper", "cpu"])
    ap.add_argument("--set", nargs="*", default=[], help="section.key=value overrides")
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args()
    print("| config | overrides | threads | points/iter | s/iteration (wall) | CPU s/iteration "
          "| points/s (wall) | model bytes |")
    print("|---|---|---|---|---|---|---|---|")
    for name in a.configs:
        cfg = override(load_config(name), a.set)
        r = measure(cfg, a.iterations, a.threads, a.device)
        print(f"| {name} | {' '.join(a.set) or '-'} | {a.threads} | {r['points_per_iter']:,} | "
              f"{r['s_per_iter']:.3f} | {r['cpu_s_per_iter']:.3f} | {r['points_per_s']:,.0f} | "
              f"{r['model_bytes']:,} |", flush=True)


if __name__ == "__main__":
    main()
