"""Output folders swapped in whole (panomap.io.swap): kill -9 at random moments while a new
folder is written leaves the old folder or the new one, never a mix, and the next write cleans
up what the killed one left."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from panomap.io.swap import new_folder

WRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from panomap.io.atomic import atomic_write_text
    from panomap.io.swap import new_folder

    target, tag = Path(sys.argv[1]), sys.argv[2]
    print("started", flush=True)
    with new_folder(target) as out:
        for i in range(40):
            atomic_write_text(out / f"{i}.txt", f"{tag} {i}\\n")
            time.sleep(0.005)
    print("done", flush=True)
""")


def _state(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in folder.iterdir()} if folder.is_dir() else {}


def _complete(tag: str) -> dict[str, str]:
    return {f"{i}.txt": f"{tag} {i}\n" for i in range(40)}


def test_a_kill_at_any_moment_leaves_the_old_folder_or_the_new_one(tmp_path):
    target = tmp_path / "instances"
    with new_folder(target) as out:
        (out / "eval.json").write_text("{}")  # scored the old folder: must go with it
    # One uninterrupted write, to know how long a write takes on this machine.
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(target), "timed"],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "started"
    t0 = time.perf_counter()
    assert proc.stdout.readline().strip() == "done"
    seconds = time.perf_counter() - t0
    proc.wait()
    old = _state(target)
    assert old == _complete("timed")
    rng = random.Random(0)
    seen = set()
    for trial in range(10):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(target), f"new{trial}"],
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "started"
        time.sleep(rng.uniform(0.0, 1.3 * seconds))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        now = _state(target)
        if now == old:
            seen.add("old")
        else:
            assert now == _complete(f"new{trial}"), f"trial {trial}: a mix {sorted(now)}"
            seen.add("new")
            old = now
    assert seen == {"old", "new"}, seen  # the kills fell both before and after the swap
    with new_folder(target) as out:
        (out / "x").write_text("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["instances"]  # leftovers removed
    assert _state(target) == {"x": "x"}


def test_an_error_in_the_block_keeps_the_old_folder_and_removes_the_new_one(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "keep").write_text("old")
    with pytest.raises(RuntimeError), new_folder(target) as out:
        (out / "half").write_text("new")
        raise RuntimeError("writer died")
    assert _state(target) == {"keep": "old"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_target_that_is_a_link_is_refused_and_its_folder_untouched(tmp_path):
    from panomap.errors import DataError

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "mine").write_text("mine")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "instances").symlink_to(elsewhere)
    with pytest.raises(DataError, match="is not a plain folder"), \
            new_folder(tmp_path / "run" / "instances") as out:
        (out / "x").write_text("x")
    assert _state(elsewhere) == {"mine": "mine"}
