"""kill -9 of `panomap instances` at random moments leaves RUN/instances as it was (with the
eval.json that scored it) or as a complete rerun writes it, never a mix; a finished rerun
leaves no stale instances/eval.json. PANOMAP_KILL_TRIALS sets the number of kills (the issue's
10 take about 6 minutes here; CI runs 3)."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

PANOMAP = [sys.executable, "-m", "panomap.cli"]
TRIALS = int(os.environ.get("PANOMAP_KILL_TRIALS", "3"))
# Another fit than the viewer run's, so the new folder differs from the old one in every car.
RERUN = ["--set", "instance.fit_iterations=4", "-q"]


def _state(run: Path) -> dict[str, bytes]:
    folder = run / "instances"
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()} if folder.is_dir() else {}


@pytest.fixture(scope="module")
def old_and_new(viewer_run, tmp_path_factory) -> tuple[Path, dict, dict, float]:
    """(the pristine old run with an eval.json, its instances, a rerun's instances, the
    rerun's duration in seconds)."""
    tmp = tmp_path_factory.mktemp("instances_swap")
    old = tmp / "old"
    shutil.copytree(viewer_run, old)
    (old / "instances" / "eval.json").write_text('{"num_cars": 0}\n')  # scored the old cars
    ref = tmp / "ref"
    shutil.copytree(old, ref)
    t0 = time.perf_counter()
    res = subprocess.run([*PANOMAP, "instances", str(ref), *RERUN], capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    new = _state(ref)
    assert "eval.json" not in new  # the rerun's folder holds no score of the old cars
    assert new != _state(old) and {k for k in new if k.endswith(".ply")}
    return old, _state(old), new, time.perf_counter() - t0


def test_a_killed_rerun_leaves_the_old_instances_or_the_new_ones(old_and_new, tmp_path):
    pristine, old, new, seconds = old_and_new
    rng = random.Random(1)
    outcomes = []
    for trial in range(TRIALS):
        run = tmp_path / f"trial{trial}"
        shutil.copytree(pristine, run)
        proc = subprocess.Popen([*PANOMAP, "instances", str(run), *RERUN],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # Uniform over the whole command, startup included, and a little past its end.
        time.sleep(rng.uniform(0.3, 1.1) * seconds)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        now = _state(run)
        assert now in (old, new), f"trial {trial}: a mix of {sorted(now)}"
        outcomes.append("old" if now == old else "new")
        shutil.rmtree(run)
    print(f"{TRIALS} kills of instances: {outcomes}")
