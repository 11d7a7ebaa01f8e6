"""Kill -9 trials: stop `simulate`, `map`, `mesh`, `instances` and `bench paper --quick` at
random moments, then check that nothing half-written is taken as complete and that a rerun (or
`map --resume`) gives the uninterrupted result.

    python benchmarks/kill_trials.py --trials 10 --seed 0 --work /tmp/kill_trials

For every command a reference run is made first. Each trial starts the command (in its own
process group, which the kill ends whole), kills it with SIGKILL after a delay drawn (seeded)
uniformly between the interpreter's start-up time and 0.95 x the reference's wall time, and
checks:

1. every output file left behind is complete: it is byte-identical to the reference's file of the
   same name (only the resumable in-progress state and temp files may differ), and a partial
   dataset or run is refused by its reader rather than read short;
2. rerunning the same command (``map``: ``--resume`` when the run folder has its config) gives a
   tree byte-identical to the reference; for ``map`` the scene model's bytes are compared and, if
   they differ, the paper's F-score at 0.5 m must be within 0.5 points; for ``bench`` (rerun
   into the same ``--out``, which resumes) every experiment's F@0.5 must be within 0.5 points
   of the reference's and every run's scene model is compared bytewise.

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
# ".instances.new-"/".old-": the staging folder of a killed `instances` (panomap.io.swap),
# which the next run removes.
TRANSIENT = ("progress.npz", "points_parts", ".tmp", ".body", ".panomap.lock", "checkpoint.",
             "map_summary.json", "run.json", ".instances.new-", ".instances.old-")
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
    """Start ``argv``, SIGKILL its process group after ``delay_s``; False if it had finished."""
    proc = subprocess.Popen(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        proc.wait(timeout=delay_s)
        return False
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # children too (a data loader, a pool)
        proc.wait()
        return True


def startup_s() -> float:
    """Wall time of starting the CLI and importing its commands (the part of a run that writes
    nothing, which a delay should not be spent on)."""
    t0 = time.perf_counter()
    subprocess.run([*PANOMAP, "--help"], env=ENV, capture_output=True, check=True)
    return time.perf_counter() - t0


def commands(work: Path, data: Path, trial: str) -> dict[str, Command]:
    """The commands writing into ``work/trial``; mesh and instances start from a copy of the
    reference run (they read a trained run); bench reads the reference city."""
    t = work / trial
    run = t / "run"
    return {
        "simulate": Command("simulate", [*PANOMAP, "simulate", "--preset", "tiny", "--seed", "1",
                                         "--out", str(t / "data")], t / "data"),
        "map": Command("map", [*PANOMAP, "map", str(data), "--out", str(run), "-q", *sets()],
                       run, [*PANOMAP, "map", str(data), "--out", str(run), "--resume", "-q"]),
        "mesh": Command("mesh", [*PANOMAP, "mesh", str(run), "-q"], run),
        "instances": Command("instances", [*PANOMAP, "instances", str(run), "-q"], run),
        "bench": Command("bench", [*PANOMAP, "bench", "paper", str(data), "--quick",
                                   "--out", str(t / "bench")], t / "bench"),
    }


# Keys of a bench result that are wall-clock measurements, not results.
_TIMING = ("_s", "_seconds", "wall", "peak_rss", "per_s")


def _untimed(obj):
    if isinstance(obj, dict):
        return {k: _untimed(v) for k, v in obj.items()
                if not any(t in str(k) for t in _TIMING)}
    if isinstance(obj, list):
        return [_untimed(v) for v in obj]
    return obj


def bench_state(out: Path) -> dict:
    """A bench folder's results (timings stripped) and each run's scene-model hash."""
    res = {p.stem: _untimed(json.loads(p.read_text()))
           for p in sorted((out / "results").glob("*.json"))}
    models = {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
              for p in sorted(out.glob("runs/*/scene_model.safetensors"))}
    return {"results": res, "models": models}


def _f05(result: dict) -> float | None:
    f = (result.get("paper") or {}).get("fscore")
    return float(f) if isinstance(f, int | float) else None


def check_bench(out: Path, ref: dict, partial: bool) -> tuple[list[str], dict]:
    """Problems of a bench folder against the reference state, and the largest F@0.5 gap."""
    state, problems, gap = bench_state(out), [], 0.0
    for key, res in state["results"].items():
        want = ref["results"].get(key)
        if want is None:
            problems.append(f"results/{key}.json is not in the reference")
            continue
        f, f_ref = _f05(res), _f05(want)
        if (f is None) != (f_ref is None):
            problems.append(f"results/{key}.json: F@0.5 {f} vs the reference's {f_ref}")
        elif f is not None:
            gap = max(gap, 100 * abs(f - f_ref))
    for rel, h in state["models"].items():
        if ref["models"].get(rel) != h:
            problems.append(f"{rel} differs from the reference")
    if partial and (out / "tables.md").is_file() and state["results"].keys() != \
            ref["results"].keys():
        problems.append("tables.md written before every experiment finished")
    if not partial:
        missing = sorted(set(ref["results"]) - set(state["results"]))
        problems += [f"results/{k}.json missing after the rerun" for k in missing]
    if gap > 0.5:
        problems.append(f"F@0.5 differs by {gap:.3f} points")
    identical = state["results"] == ref["results"] and state["models"] == ref["models"]
    differ = sorted(k for k, r in state["results"].items() if r != ref["results"].get(k))
    return problems, {"fscore_max_diff_points": round(gap, 3), "results_identical": identical,
                      "results_differ": differ}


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


def trials(work: Path, names: list[str], count: int, seed: int, log=print,
           report_path: Path | None = None, reuse: bool = False) -> dict:
    """Run ``count`` kill trials of each command in ``names``; returns the report (also written
    to ``report_path`` after every trial, so a stopped campaign keeps what it measured).
    ``reuse``: keep the reference runs (and their timings) of an earlier campaign in ``work``."""
    work = Path(work)
    order = ["map", "mesh", "instances"]  # each one's output is the next one's input
    last = max((order.index(n) for n in names if n in order), default=-1)
    saved = work / "ref" / "timing.json"
    if reuse and saved.is_file():  # the references of an earlier, stopped campaign
        timing = json.loads(saved.read_text())
        startup = timing["startup"]
        for old in work.iterdir():
            if old.name not in ("ref", "trained"):
                shutil.rmtree(old)
        ref_cmds = commands(work, work / "ref" / "data", "ref")
    else:
        shutil.rmtree(work, ignore_errors=True)
        ref_cmds = commands(work, work / "ref" / "data", "ref")
        startup = startup_s()  # also warms the file cache: the reference is no cold start
        timing = {"startup": startup, "simulate": ref_cmds["simulate"].run()}
        ref_cmds = commands(work, ref_cmds["simulate"].out, "ref")
        for name in order[:last + 1]:
            timing[name] = ref_cmds[name].run()
        if "bench" in names:
            timing["bench"] = ref_cmds["bench"].run()
        saved.write_text(json.dumps(timing))
    data = ref_cmds["simulate"].out
    if "bench" in names:
        ref_bench = bench_state(ref_cmds["bench"].out)
    trained = work / "trained"  # the reference run before mesh/instances
    if last >= 0:
        if not trained.is_dir():
            shutil.copytree(ref_cmds["map"].out, trained)
            for sub in ("mesh", "instances"):
                shutil.rmtree(trained / sub, ignore_errors=True)
        ref_model = (ref_cmds["map"].out / "scene_model.safetensors").read_bytes()
    ref_trees = {"simulate": tree(data), "run": tree(ref_cmds["map"].out)}
    ref_f = None
    rng = np.random.default_rng(seed)
    report = {"timing_s": timing, "commands": {}}

    def record(name: str, i: int, row: dict, rows: list[dict], scratch: Path) -> None:
        """Log the trial, drop its folder and save the report so far."""
        log(f"{name} trial {i}: {row}")
        rows.append(row)
        shutil.rmtree(scratch, ignore_errors=True)
        report["commands"][name] = _summary(count, rows)
        _save(report, report_path)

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
            delay = float(rng.uniform(min(startup, 0.5 * timing[name]), 0.95 * timing[name]))
            killed = kill_after(cmd.argv, delay)
            row = {"delay_s": round(delay, 2), "killed": killed}
            if name == "bench":
                problems = check_bench(cmd.out, ref_bench, partial=True)[0] if killed else []
                cmd.run()
                after, extra = check_bench(cmd.out, ref_bench, partial=False)
                row |= {"partial_problems": problems, "rerun_problems": after, **extra}
                row["ok"] = not problems and not after
                record(name, i, row, rows, cmd.out.parent)
                continue
            ref = ref_trees["simulate" if name == "simulate" else "run"]
            problems = check_partial(name, cmd.out, ref) if killed else []
            resumed = name == "map" and (cmd.out / "config.yaml").is_file()
            cmd.run(cmd.rerun if resumed else None)
            after = tree(cmd.out)
            row |= {"resumed": resumed, "partial_problems": problems}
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
            record(name, i, row, rows, cmd.out.parent)
    return report


def _summary(count: int, rows: list[dict]) -> dict:
    return {"trials": count, "done": len(rows), "killed": sum(r["killed"] for r in rows),
            "survived": sum(r["ok"] for r in rows), "rows": rows}


def _save(report: dict, path: Path | None) -> None:
    if path is not None:
        path.write_text(json.dumps(report, indent=2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", type=Path, default=Path("/tmp/panomap_kill_trials"))
    ap.add_argument("--commands", default="simulate,map,mesh,instances,bench")
    ap.add_argument("--json", type=Path, help="Also write the report here.")
    ap.add_argument("--reuse-reference", action="store_true",
                    help="Keep the reference runs of an earlier campaign in --work.")
    a = ap.parse_args()
    report = trials(a.work, a.commands.split(","), a.trials, a.seed, report_path=a.json,
                    reuse=a.reuse_reference)
    summary = {k: {m: v[m] for m in ("trials", "killed", "survived")}
               for k, v in report["commands"].items()}
    print(json.dumps({"timing_s": report["timing_s"], "summary": summary}, indent=2),
          flush=True)


if __name__ == "__main__":
    main()
