"""Time to quality: F@0.1 m (paper protocol) against the CPU seconds of `map` + `mesh`, for
several training budgets of the default preset, with the TSDF baselines' points beside them.

    .venv/bin/python benchmarks/time_to_quality.py --data DATA [--out docs/img/ttq.png]
        [--budgets 2:60 4:120 8:240] [--vdbfusion-python VENV/bin/python]

A budget is ``iterations_per_keyframe:final_iterations`` (the default preset is 8:240). Each
point is one run: its CPU is the children's user + system time (getrusage), so the figure holds
on a shared box; F comes from `panomap eval`. The Open3D TSDF baseline is scored by the same
evaluation (`panomap baseline tsdf`); VDBFusion, which has no scorer here, is drawn as a
vertical line at its CPU seconds (benchmarks/speed.py runs it the same way).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from speed import _TSDF, _VDB, PANOMAP, child, export_scans  # noqa: E402


def f01(metrics: dict) -> float:
    return float(metrics["paper"]["by_threshold"]["0.1"]["fscore"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--work", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs/img/time_to_quality.png"))
    ap.add_argument("--budgets", nargs="+", default=["2:60", "4:120", "8:240"])
    ap.add_argument("--vdbfusion-python")
    a = ap.parse_args()
    work = a.work or Path(tempfile.mkdtemp(prefix="panomap-ttq-"))
    points = []
    print("| budget (iterations/keyframe : final) | map + mesh CPU s | F@0.1 | F@0.2 | mIoU |")
    print("|---|---:|---:|---:|---:|")
    for budget in a.budgets:
        per_kf, final = budget.split(":")
        run = work / f"run_{per_kf}_{final}"
        sets = ["--set", f"train.iterations_per_keyframe={per_kf}",
                "--set", f"train.final_iterations={final}"]
        cpu = child([*PANOMAP, "map", str(a.data), "--out", str(run), "--overwrite", "-q",
                     *sets])["cpu_s"]
        cpu += child([*PANOMAP, "mesh", str(run), "-q"])["cpu_s"]
        child([*PANOMAP, "eval", str(run)])
        m = json.loads((run / "metrics.json").read_text())
        by = m["paper"]["by_threshold"]
        points.append((budget, cpu, f01(m)))
        print(f"| {budget} | {cpu:.1f} | {by['0.1']['fscore']:.3f} | {by['0.2']['fscore']:.3f} "
              f"| {m['semantic']['miou']:.3f} |", flush=True)
    tsdf = work / "tsdf"
    child([*PANOMAP, "baseline", "tsdf", str(a.data), "--out", str(tsdf), "--overwrite"])
    m = json.loads((tsdf / "metrics.json").read_text())
    cpu = child([sys.executable, "-c", _TSDF, str(a.data), str(work / "tsdf.ply")])["cpu_s"]
    tsdf_point = (cpu, f01(m))
    by = m["paper"]["by_threshold"]
    print(f"| Open3D TSDF 0.1 m, keyframes (fuse, mesh, label) | {cpu:.1f} | "
          f"{by['0.1']['fscore']:.3f} | {by['0.2']['fscore']:.3f} | {m['semantic']['miou']:.3f} |")
    vdb = None
    if a.vdbfusion_python:
        scans = work / "vdb_all"
        export_scans(a.data, scans, False)
        vdb = child([a.vdbfusion_python, "-c", _VDB, str(scans)])["cpu_s"]
        print(f"\nVDBFusion 0.1 m, all scans: {vdb:.1f} CPU s")
    plot(points, tsdf_point, vdb, a.out)


def plot(points, tsdf_point, vdb, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from panomap.io.atomic import atomic_write

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([p[1] for p in points], [p[2] for p in points], "o-", label="panomap (default)")
    for budget, cpu, f in points:
        ax.annotate(budget, (cpu, f), textcoords="offset points", xytext=(4, -10), fontsize=8)
    ax.plot([tsdf_point[0]], [tsdf_point[1]], "s", label="Open3D TSDF 0.1 m")
    if vdb is not None:
        ax.axvline(vdb, ls="--", c="grey", label="VDBFusion 0.1 m CPU s")
        ax.axvline(5 * vdb, ls=":", c="grey", label="5x VDBFusion")
    ax.set_xlabel("CPU seconds (map + mesh)")
    ax.set_ylabel("F@0.1 m (paper protocol)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
