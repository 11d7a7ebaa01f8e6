"""Preset changes side by side: `map` + `mesh` CPU seconds and quality for each variant.

    .venv/bin/python benchmarks/preset_sweep.py --data DATA \\
        base= h32="model.hidden_dim=32 model.semantic_hidden_dim=32" \\
        h32_s1="model.hidden_dim=32 model.semantic_hidden_dim=32 train.seed=1"

Each variant is ``NAME=SETS``: space-separated ``SECTION.KEY=VALUE`` fields given to `map` as
``--set`` (empty: the defaults). Each runs `map`, `mesh` and `eval` as child processes; CPU is
the children's user + system time (getrusage), so the column holds on a shared box, and the
variants run one after another in one invocation so their CPU seconds compare. F-scores are the
paper protocol's at 0.1 / 0.2 / 0.5 m, mIoU the semantic head's at the GT points.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from speed import PANOMAP, child  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--work", type=Path)
    ap.add_argument("variants", nargs="+", help="NAME=SETS (see the docstring)")
    a = ap.parse_args()
    work = a.work or Path(tempfile.mkdtemp(prefix="panomap-sweep-"))
    print("| variant | map CPU s | mesh CPU s | F@0.1 | F@0.2 | F@0.5 | mIoU | map MB |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for spec in a.variants:
        name, _, fields = spec.partition("=")
        sets = [x for f in fields.split() for x in ("--set", f)]
        run = work / name
        cpu_map = child([*PANOMAP, "map", str(a.data), "--out", str(run), "--overwrite", "-q",
                         *sets])["cpu_s"]
        cpu_mesh = child([*PANOMAP, "mesh", str(run), "-q"])["cpu_s"]
        child([*PANOMAP, "eval", str(run)])
        m = json.loads((run / "metrics.json").read_text())
        by = m["paper"]["by_threshold"]
        print(f"| {name} | {cpu_map:.1f} | {cpu_mesh:.1f} | {100 * by['0.1']['fscore']:.2f} | "
              f"{100 * by['0.2']['fscore']:.2f} | {100 * m['paper']['fscore']:.2f} | "
              f"{100 * m['semantic']['miou']:.2f} | {m['memory']['map_bytes'] / 1e6:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
