"""The fidelity ablation: one row per encoding x supervision, each mapped, meshed and scored.

    python benchmarks/fidelity_ablation.py DATA --out runs/ablation [--variants hash_grid/rays ...]

Encodings: ``fourier`` (configs/cpu_fourier.yaml's network, mesher and learning rate),
``hash_grid`` and ``sparse_grid`` (configs/cpu.yaml's). Supervision: ``three_layer`` (the paper's
losses on its three-layer samples, no rays), ``rays`` (configs/cpu.yaml: the ray BCE, with the
three-layer samples feeding only the eikonal term) and ``both`` (the paper's losses and the rays).
Each row's CPU seconds are this process's CPU time for training alone. Finished rows are read
back from ``OUT/<variant>/row.json``, so an interrupted run continues where it stopped.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from panomap import Run
from panomap.config import Config, load_config, with_overrides

ENCODINGS = ("fourier", "hash_grid", "sparse_grid")
SUPERVISION = ("three_layer", "rays", "both")
PAPER_LOSSES = {"surface_weight": 3.0, "normal_weight": 1.0, "off_surface_weight": 0.1,
                "eikonal_weight": 1.0}
NO_RAYS = {"ray_near_samples": 0, "ray_free_samples": 0, "ray_behind_samples": 0}


def variant_config(encoding: str, supervision: str) -> Config:
    base = load_config("cpu_fourier") if encoding == "fourier" else Config()
    if encoding == "sparse_grid":
        base = with_overrides(base, "ablation", model={"encoding": "sparse_grid"})
    rays = {k: v for k, v in Config().sampling.model_dump().items() if k.startswith("ray_")}
    ray_loss = {k: getattr(Config().loss, k) for k in ("ray_weight", "ray_sigmoid_scale_m")}
    if supervision == "three_layer":
        return with_overrides(base, "ablation", sampling=NO_RAYS,
                              loss={**PAPER_LOSSES, "ray_weight": 0.0})
    if supervision == "rays":
        return with_overrides(base, "ablation", sampling=rays,
                              loss={**ray_loss, "surface_weight": 0.0, "normal_weight": 0.0,
                                    "off_surface_weight": 0.0, "eikonal_weight": 0.1})
    return with_overrides(base, "ablation", sampling=rays, loss={**PAPER_LOSSES, **ray_loss})


def score(run: Run, cfg: Config) -> dict:
    t0 = time.process_time()
    summary = run.train(progress=False)
    cpu_s = time.process_time() - t0
    run.mesh(progress=False)
    m = run.evaluate()
    by = m["prbonn"]["by_threshold"]
    return {
        "f01": by["0.1"]["fscore"], "f02": by["0.2"]["fscore"], "f05": m["paper"]["fscore"],
        "p05": m["paper"]["precision"], "cd_l1_m": m["paper"]["chamfer_l1_m"],
        "miou": m["semantic"]["miou"], "query_map_mb": m["memory"]["query_map_bytes"] / 1e6,
        "mapping_state_mb": m["memory"]["mapping_state_bytes"] / 1e6, "train_cpu_s": cpu_s,
        "iterations": summary["iterations"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--variants", nargs="*",
                    default=[f"{e}/{s}" for e in ENCODINGS for s in SUPERVISION])
    a = ap.parse_args()
    rows = {}
    for v in a.variants:
        encoding, supervision = v.split("/")
        folder = a.out / v.replace("/", "-")
        done = folder / "row.json"
        if done.is_file():
            rows[v] = json.loads(done.read_text())
            continue
        cfg = variant_config(encoding, supervision)
        run = Run.create(folder, config=cfg, data=a.data, overwrite=True, latest=False)
        rows[v] = score(run, cfg)
        Run.write_json(done, rows[v])
        print(v, json.dumps(rows[v]))
    head = ("| variant | F@0.1 | F@0.2 | F@0.5 | P@0.5 | CD-L1 (m) | mIoU | query map (MB) | "
            "mapping state (MB) | train CPU s |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    lines = [head] + [
        f"| {v} | {r['f01']:.1%} | {r['f02']:.1%} | {r['f05']:.1%} | {r['p05']:.1%} | "
        f"{r['cd_l1_m']:.3f} | {r['miou']:.1%} | {r['query_map_mb']:.2f} | "
        f"{r['mapping_state_mb']:.1f} | {r['train_cpu_s']:.0f} |" for v, r in rows.items()]
    table = "\n".join(lines).replace("%", " %")
    (a.out / "ablation.md").write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
