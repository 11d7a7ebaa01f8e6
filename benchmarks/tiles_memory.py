"""Peak RSS and time of `panomap map` against the number of scans, tiled and untiled.

    python benchmarks/tiles_memory.py DATA OUT --scans 100 300 1000 [--tiles 100] \
        [--set train.iterations_per_keyframe=1 ...] [--untiled]

Each point is one `panomap map DATA --max-scans N` in its own process under `/usr/bin/time`
(peak resident set size of that process: the single-process path, no Ray), so the numbers are
what one machine needs. Extra ``--set`` assignments go to every run (e.g. fewer iterations: the
memory of a run does not depend on how long each keyframe trains, only on what it keeps).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path


def measure(cmd: list[str]) -> dict:
    out = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{out.stderr[-2000:]}")

    def field(name: str) -> str:
        return re.search(rf"{re.escape(name)}: (.+)", out.stderr).group(1).strip()

    wall = field("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":")
    return {"peak_rss_mb": int(field("Maximum resident set size (kbytes)")) / 1024,
            "wall_s": sum(float(x) * 60 ** k for k, x in enumerate(reversed(wall))),
            "user_s": float(field("User time (seconds)"))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--scans", type=int, nargs="+", required=True)
    ap.add_argument("--tiles", type=float, default=100.0)
    ap.add_argument("--config", default="cpu")
    ap.add_argument("--set", dest="sets", nargs="*", default=[])
    ap.add_argument("--untiled", action="store_true", help="Also map each count untiled.")
    a = ap.parse_args()
    panomap = str(Path(sys.executable).with_name("panomap"))
    rows = []
    for n in a.scans:
        for tiled in (True, False) if a.untiled else (True,):
            run = a.out / f"{'tiled' if tiled else 'untiled'}_{n}"
            cmd = [panomap, "map", str(a.data), "--config", a.config, "--max-scans", str(n),
                   "--out", str(run), "--overwrite", "-q"]
            cmd += [x for s in a.sets for x in ("--set", s)]
            cmd += ["--tiles", f"{a.tiles:g}"] if tiled else []
            row = {"scans": n, "tiled": tiled, **measure(cmd)}
            s = json.loads((run / "map_summary.json").read_text())
            row |= {k: s.get(k) for k in ("keyframes", "tiles", "tile_keyframes",
                                          "replay_points", "model_bytes")}
            rows.append(row)
            print(json.dumps(row), flush=True)
    print("| scans | map | keyframes | tiles | keyframe-tile pairs | peak RSS (MB) | wall (s) | "
          "user CPU (s) |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['scans']} | {'tiled' if r['tiled'] else 'untiled'} | {r['keyframes']} | "
              f"{r['tiles'] or '-'} | {r['tile_keyframes'] or '-'} | {r['peak_rss_mb']:.0f} | "
              f"{r['wall_s']:.0f} | {r['user_s']:.0f} |")


if __name__ == "__main__":
    main()
