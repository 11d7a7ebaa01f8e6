"""Sweep the Fourier sigma (and optionally other keys): map, then score against ground truth.

    .venv/bin/python benchmarks/fourier_sigma_sweep.py SIM_OUT --sigmas 4 8 16 32 \
        --config cpu --max-scans 45 --out /tmp/sweep

SIM_OUT is a `panomap simulate` folder. Each row is one `panomap map` run scored with
benchmarks/scene_quality.py (median |sdf| at ground-truth points, semantic accuracy, both also
over the ground truth the partial run observed, and the SDF 1 m above the ground, which catches
a field that collapses to zero near the data).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).parent))
from scene_quality import score  # noqa: E402

from panomap.config import dump_config, load_config  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sim_out", type=Path)
    ap.add_argument("--sigmas", type=float, nargs="+", default=[4.0, 8.0, 16.0, 32.0])
    ap.add_argument("--config", default="cpu")
    ap.add_argument("--max-scans", type=int, default=45)
    ap.add_argument("--out", type=Path, default=Path("/tmp/panomap_sigma_sweep"))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    print("| sigma | map s | median abs sdf m (all GT / observed GT) "
          "| semantic acc (all / observed)"
          " | sdf 1 m above ground m |")
    print("|---|---|---|---|---|")
    for sigma in a.sigmas:
        cfg = load_config(a.config)
        cfg.model.fourier_sigma = sigma
        cfg_path = a.out / f"sigma_{sigma:g}.yaml"
        dump_config(cfg, cfg_path)
        run = a.out / f"run_sigma_{sigma:g}"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "panomap.cli", "map", str(a.sim_out), "--config",
                        str(cfg_path), "--out", str(run), "--max-scans", str(a.max_scans), "-q"],
                       check=True, capture_output=True)
        s = score(run, a.sim_out)
        (run / "quality.yaml").write_text(yaml.safe_dump(s))
        print(f"| {sigma:g} | {time.perf_counter() - t0:.0f} | {s['median_abs_sdf_m']:.3f} / "
              f"{s['observed_median_abs_sdf_m']:.3f} | {s['semantic_accuracy']:.3f} / "
              f"{s['observed_semantic_accuracy']:.3f} | {s['median_sdf_1m_above_ground_m']:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
