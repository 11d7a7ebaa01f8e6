"""Kill -9 trials: stop `simulate`, `map`, `mesh` and `instances` at random moments, then check
that nothing half-written is taken as complete and that a rerun (or `map --resume`) gives the
uninterrupted result.

    python benchmarks/kill_trials.py --trials 10 --seed 0 --work /tmp/kill_trials

For every command a reference run is made first. Each trial starts the command, kills it with
SIGKILL after a delay drawn (seeded) from [0.1, 1.0] x the reference's wall time, and checks:

1. every output file left behind is complete: it is byte-identical to the reference's file of the
   same name (only the resumable in-progress state and temp files may differ), and a partial
   dataset or run is refused by its reader rather than read short;
2. rerunning the same command (``map``: ``--resume`` when the run folder has its config) gives a
   tree byte-identical to the reference; for ``map`` the scene model's bytes are compared and, if
   they differ, the paper's F-score at 0.5 m must be within 0.5 points.

tests/test_kill_trials.py runs 2 trials per command from this module in CI.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

PANOMAP = [sys.executable, "-m", "panomap.cli"]
# cpu.yaml cut down as in tests/test_demo.py, one thread so that runs repeat bit for bit.
FAST = ["train.iterations_per_keyframe=3", "train.final_iterations=60", "train.num_threads=1",
        "train.checkpoint_every_keyframes=1", "mesh.resolution_m=0.4",
        "eval.num_sample_points=100000", "eval.miou_max_points=50000",
        "instance.fit_iterations=10", "instance.grid_resolution=24"]
# In-progress state that a rerun may leave different or remove, and the atomic writer's temps.
TRANSIENT = ("progress.npz", "points_parts", ".tmp", ".body", ".panomap.lock", "checkpoint.",
             "map_summary.json", "run.json")
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1"}


def transient(rel: str) -> bool:
    # mesh.ply.v / mesh.ply.f: the ground-truth mesh's body files before it is assembled
    return any(t in rel for t in TRANSIENT) or rel.endswith((".ply.v", ".ply.f"))


def tree(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root`` that is an output (not in-progress state)."""
    out = {}
    for p in sorted(Path(root).rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_file() and not transient(rel):
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def sets(extra: list[str] | None = None) -> list[str]:
    return [a for s in FAST + (extra or []) for a in ("--set", s)]


@dataclass
class Command:
    """One command under test: how to start it, where it writes, how to rerun it."""

    name: str
    argv: list[str]
    out: Path  # the folder it fills
    rerun: list[str] = field(default_factory=list)  # default: argv again

    def run(self, argv: list[str] | None = None) -> float:
        t0 = time.perf_counter()
        res = subprocess.run(argv or self.argv, env=ENV, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(argv or self.argv)} failed:\n{res.stderr[-2000:]}")
        return time.perf_counter() - t0


def kill_after(argv: list[str], delay_s: float) -> bool:
    """Start ``argv``, SIGKILL it after ``delay_s``; False if it had finished by then."""
    proc = subprocess.Popen(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        proc.wait(timeout=delay_s)
        return False
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        return True


def commands(work: Path, data: Path, trial: str) -> dict[str, Command]:
    """The four commands writing into ``work/trial``; mesh and instances start from a copy of
    the reference run (they read a trained run)."""
    t = work / trial
    run = t / "run"
    return {
        "simulate": Command("simulate", [*PANOMAP, "simulate", "--preset", "tiny", "--seed", "1",
                                         "--out", str(t / "data")], t / "data"),
        "map": Command("map", [*PANOMAP, "map", str(data), "--out", str(run), "-q", *sets()],
                       run, [*PANOMAP, "map", str(data), "--out", str(run), "--resume", "-q"]),
        "mesh": Command("mesh", [*PANOMAP, "mesh", str(run), "-q"], run),
        "instances": Command("instances", [*PANOMAP, "instances", str(run), "-q"], run),
    }


def check_partial(name: str, out: Path, ref: dict[str, str]) -> list[str]:
    """What a kill left behind that is not complete: files that differ from the reference's,
    and partial outputs that a reader accepts."""
    problems = [f"{rel} differs from the reference" for rel, h in tree(out).items()
                if rel in ref and ref[rel] != h]
    problems += [f"{rel} is not in the reference" for rel in tree(out) if rel not in ref]
    if name == "simulate" and (out / "sequences" / "00" / "poses.txt").is_file():
        from panomap.errors import PanomapError
        from panomap.io import open_dataset

        complete = (out / "ground_truth" / "sim.json").is_file()
        try:
            seq = open_dataset(out)
            read = [seq[i] for i in range(len(seq))]
            if not complete and len(read) < 10:
                problems.append("a partial simulation was read as a shorter dataset")
        except PanomapError:
            pass  # refused in one sentence: fine for a partial output
    if name == "map" and (out / "checkpoint.safetensors").is_file():
        from panomap.scene.checkpoint import load_state

        load_state(out / "checkpoint.safetensors")  # must load (atomic), whatever its step
    return problems


def _written_by(name: str, rel: str) -> bool:
    """Whether the reference file ``rel`` is an output of command ``name``."""
    if name == "mesh":
        return rel.startswith("mesh/scene")
    if name == "instances":
        return rel.startswith("instances/") or rel == "mesh/panoptic.ply"
    return True  # simulate: the whole tree


def fscore(run: Path) -> float:
    for stage in ("mesh", "eval"):
        subprocess.run([*PANOMAP, stage, str(run), "-q"], env=ENV, check=True,
                       capture_output=True)
    return json.loads((run / "metrics.json").read_text())["paper"]["fscore"]


def trials(work: Path, names: list[str], count: int, seed: int, log=print) -> dict:
    """Run ``count`` kill trials of each command in ``names``; returns the report."""
    work = Path(work)
    shutil.rmtree(work, ignore_errors=True)
    ref_cmds = commands(work, work / "ref" / "data", "ref")
    timing = {"simulate": ref_cmds["simulate"].run()}
    data = ref_cmds["simulate"].out
    ref_cmds = commands(work, data, "ref")
    # The reference stages the trials need: each one's output is the next one's input.
    order = ["map", "mesh", "instances"]
    last = max((order.index(n) for n in names if n in order), default=-1)
    for name in order[:last + 1]:
        timing[name] = ref_cmds[name].run()
    trained = work / "trained"  # the reference run before mesh/instances
    shutil.copytree(ref_cmds["map"].out, trained)
    for sub in ("mesh", "instances"):
        shutil.rmtree(trained / sub, ignore_errors=True)
    ref_trees = {"simulate": tree(data), "run": tree(ref_cmds["map"].out)}
    ref_model = (ref_cmds["map"].out / "scene_model.safetensors").read_bytes()
    ref_f = None
    rng = np.random.default_rng(seed)
    report = {"timing_s": timing, "commands": {}}
    for name in names:
        rows = []
        for i in range(count):
            cmds = commands(work, data, f"{name}_{i}")
            cmd = cmds[name]
            if name in ("mesh", "instances"):
                shutil.copytree(trained, cmd.out)
                if name == "instances":  # instances uses the reference mesh
                    shutil.copytree(ref_cmds["map"].out / "mesh", cmd.out / "mesh")
                    (cmd.out / "mesh" / "panoptic.ply").unlink(missing_ok=True)
            delay = float(rng.uniform(0.1, 1.0)) * timing[name]
            killed = kill_after(cmd.argv, delay)
            ref = ref_trees["simulate" if name == "simulate" else "run"]
            problems = check_partial(name, cmd.out, ref) if killed else []
            resumed = name == "map" and (cmd.out / "config.yaml").is_file()
            cmd.run(cmd.rerun if resumed else None)
            after = tree(cmd.out)
            row = {"delay_s": round(delay, 2), "killed": killed, "resumed": resumed,
                   "partial_problems": problems}
            if name == "map":
                model = (cmd.out / "scene_model.safetensors").read_bytes()
                row["scene_model_identical"] = model == ref_model
                if model != ref_model:
                    ref_f = ref_f if ref_f is not None else fscore(ref_cmds["map"].out)
                    row["fscore_diff_points"] = round(100 * abs(fscore(cmd.out) - ref_f), 3)
                row["ok"] = not problems and (model == ref_model
                                              or row["fscore_diff_points"] <= 0.5)
            else:
                want = {k: v for k, v in ref.items() if _written_by(name, k)}
                diff = sorted(k for k in want if after.get(k) != want[k])
                row["rerun_differs"] = diff
                row["ok"] = not problems and not diff
            log(f"{name} trial {i}: {row}")
            rows.append(row)
            shutil.rmtree(cmd.out.parent, ignore_errors=True)
        report["commands"][name] = {
            "trials": count, "killed": sum(r["killed"] for r in rows),
            "survived": sum(r["ok"] for r in rows), "rows": rows}
    return report


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", type=Path, default=Path("/tmp/panomap_kill_trials"))
    ap.add_argument("--commands", default="simulate,map,mesh,instances")
    ap.add_argument("--json", type=Path, help="Also write the report here.")
    a = ap.parse_args()
    report = trials(a.work, a.commands.split(","), a.trials, a.seed)
    summary = {k: {m: v[m] for m in ("trials", "killed", "survived")}
               for k, v in report["commands"].items()}
    print(json.dumps({"timing_s": report["timing_s"], "summary": summary}, indent=2))
    if a.json:
        a.json.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
