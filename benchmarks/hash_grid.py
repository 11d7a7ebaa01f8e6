"""Hash-grid costs on this CPU: one training step with the analytic (double backward) eikonal
term against the finite-difference one, and the query rate the mesher sees.

    python benchmarks/hash_grid.py [--points 4096] [--repeats 10]

Both steps use configs/cpu.yaml's network (10 levels, 2^16 rows, 2x64 MLPs) on random points of
a 300 m cube; ratios are measured in one run, alternating the two so load changes hit both.
"""

from __future__ import annotations

import argparse
import time

import torch

from panomap.config import Config
from panomap.scene.losses import scene_loss
from panomap.scene.model import SceneModel


def step_seconds(model, opt, cfg_loss, n: int, gen: torch.Generator) -> float:
    surf = torch.rand(n, 3, generator=gen) * 1.6 - 0.8
    normal = torch.nn.functional.normalize(torch.randn(n, 3, generator=gen), dim=-1)
    label = torch.randint(1, 20, (n,), generator=gen)
    off = torch.rand(n // 4, 3, generator=gen) * 2 - 1
    ray = torch.rand(4 * n, 3, generator=gen) * 1.6 - 0.8
    target = torch.randn(4 * n, generator=gen) * 0.2
    t0 = time.perf_counter()
    loss, _ = scene_loss(model, surf, normal, label, off, cfg_loss, ray, target)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=10)
    a = ap.parse_args()
    torch.set_num_threads(1)
    cfg = Config()
    model = SceneModel(cfg.model, 150.0)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)
    modes = {"finite_difference": cfg.loss,
             "analytic": cfg.loss.model_copy(update={"gradient": "analytic",
                                                     "eikonal_points_per_iter": 1024})}
    times = {k: [] for k in modes}
    for lc in modes.values():  # warm-up
        step_seconds(model, opt, lc, a.points, gen)
    for _ in range(a.repeats):
        for k, lc in modes.items():
            times[k].append(step_seconds(model, opt, lc, a.points, gen))
    for k, ts in times.items():
        ts.sort()
        print(f"{k:>17}: median step {1e3 * ts[len(ts) // 2]:.0f} ms")
    ratio = sorted(times["analytic"])[a.repeats // 2] / sorted(times["finite_difference"])[
        a.repeats // 2]
    print(f"analytic / finite difference: {ratio:.2f}x")
    p = torch.rand(262_144, 3, generator=gen) * 2 - 1
    with torch.no_grad():
        t0 = time.perf_counter()
        model.sdf_m(p)
        dt = time.perf_counter() - t0
    print(f"queries: {len(p) / dt:,.0f} SDF values/s")


if __name__ == "__main__":
    main()
