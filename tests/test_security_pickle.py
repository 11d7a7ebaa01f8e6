"""No code runs from a map file: crafted pickles are refused everywhere a map or prior is opened.

Each crafted file would create a marker file if it were unpickled; every test checks both that
the load is refused with one sentence naming the file and that the marker never appears.
"""

from __future__ import annotations

import os
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import StreetDataset, small_config

from panomap.errors import DataError
from panomap.io import tensorfile
from panomap.scene.checkpoint import CHECKPOINT_NAME, SCENE_MODEL_NAME, load_state

SRC = Path(__file__).resolve().parents[1] / "src" / "panomap"


class Evil:
    """Unpickling this runs ``touch MARKER``."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _evil_files(folder: Path, marker: Path) -> dict[str, Path]:
    """The same payload as a torch.save zip and as a bare pickle, under every name we open."""
    folder.mkdir(parents=True, exist_ok=True)
    payload = {"model": Evil(marker), "state_dict": Evil(marker), "format": 1}
    out = {}
    for name in (CHECKPOINT_NAME, SCENE_MODEL_NAME, "checkpoint.pt", "scene_model.pt"):
        torch.save(payload, folder / name)
        out[name] = folder / name
    (folder / "bare.pkl").write_bytes(pickle.dumps(payload))
    out["bare"] = folder / "bare.pkl"
    return out


def test_crafted_map_files_are_refused_and_run_nothing(tmp_path, capsys):
    from panomap.cli import main
    from panomap.instance.prior import CarPrior
    from panomap.scene import SceneMap

    marker = tmp_path / "PWNED"
    run = tmp_path / "run"
    files = _evil_files(run, marker)
    for name in (CHECKPOINT_NAME, SCENE_MODEL_NAME):
        with pytest.raises(DataError, match=re.escape(name) + ".*old pickle-based format"):
            load_state(files[name])
    with pytest.raises(DataError, match="convert-legacy"):
        SceneMap.load(run)
    for prior in (files["bare"], files["checkpoint.pt"]):
        with pytest.raises(DataError, match=re.escape(prior.name)):
            CarPrior.load(prior)
    for argv in (["mesh", str(run)], ["convert-legacy", str(run)],
                 ["convert-legacy", str(files["scene_model.pt"])]):
        with pytest.raises(SystemExit) as done:
            main(argv)
        assert done.value.code == 2, argv
        err = capsys.readouterr().err
        assert "Traceback" not in err and str(run) in err.replace("\n", ""), argv
    assert not marker.exists(), "a crafted file ran code when it was opened"


def test_convert_legacy_refuses_any_global_but_numpy_arrays(tmp_path):
    from panomap.legacy import load_legacy

    marker = tmp_path / "PWNED"
    files = _evil_files(tmp_path / "run", marker)
    with pytest.raises(DataError, match="asks to import posix.system"):
        load_legacy(files["scene_model.pt"])
    with pytest.raises(DataError, match="bare.pkl: is not a readable torch file"):
        load_legacy(files["bare"])
    assert not marker.exists()


def test_an_old_run_folder_converts_once_and_then_loads_and_resumes(tmp_path):
    """A run written in the old pickle format (same dicts, torch.save) converts losslessly."""
    from panomap.legacy import convert
    from panomap.scene import SceneMap
    from panomap.scene.trainer import Trainer

    cfg = small_config(iterations=2, final=2)
    run = tmp_path / "run"
    Trainer(cfg, StreetDataset(num_scans=2, beams=8, azimuths=90), run,
            torch.device("cpu")).run(False)
    probe = np.random.default_rng(0).uniform(-5, 5, (50, 3))
    want = SceneMap.load(run).sdf(probe)
    for new, old in ((CHECKPOINT_NAME, "checkpoint.pt"), (SCENE_MODEL_NAME, "scene_model.pt")):
        blob = load_state(run / new)
        blob["format"] = 1
        torch.save(blob, run / old)  # what the previous release wrote
        (run / new).unlink()
    with pytest.raises(DataError, match="panomap convert-legacy"):
        SceneMap.load(run)
    assert sorted(p.name for p in convert(run)) == [CHECKPOINT_NAME, SCENE_MODEL_NAME]
    assert np.array_equal(SceneMap.load(run).sdf(probe), want)
    again = Trainer(cfg, StreetDataset(num_scans=2, beams=8, azimuths=90), run,
                    torch.device("cpu"))
    again.load_checkpoint(run / CHECKPOINT_NAME)
    assert again.next_keyframe == 2 and again.final_done == 2


def test_tensorfile_round_trips_every_node_type_and_names_bad_files(tmp_path):
    tree = {"t": torch.arange(4, dtype=torch.float32), "a": np.ones((2, 3), np.uint8),
            "b": np.array([True, False]), "s": np.float64(2.5), "tup": (1, 0.5, "x"),
            "ints": {0: {"step": torch.tensor(3.0)}, 7: None}, "big": 2**100,
            "nested": [{"__tensor__": "not a marker, a key"}], "empty": np.zeros((0, 3))}
    path = tensorfile.save(tmp_path / "x.safetensors", tree, "test-kind")
    back = tensorfile.load(path, "test-kind")
    assert torch.equal(back["t"], tree["t"]) and np.array_equal(back["a"], tree["a"])
    assert back["b"].dtype == np.bool_ and back["s"] == 2.5 and back["tup"] == (1, 0.5, "x")
    assert torch.equal(back["ints"][0]["step"], torch.tensor(3.0)) and back["ints"][7] is None
    assert back["big"] == 2**100 and back["nested"] == tree["nested"]
    assert back["empty"].shape == (0, 3)
    assert tensorfile.dumps(tree, "test-kind") == path.read_bytes()  # same content, same bytes
    with pytest.raises(DataError, match="x.safetensors: is a 'test-kind' file, not a 'other'"):
        tensorfile.load(path, "other")
    path.write_bytes(path.read_bytes()[:-3])
    with pytest.raises(DataError, match="x.safetensors: cannot be read as a panomap file"):
        tensorfile.load(path, "test-kind")


def test_the_library_never_unpickles_and_only_safe_loads_yaml():
    """A source check: no pickle, no weights_only=False, no allow_pickle=True, no yaml.load."""
    banned = re.compile(r"import pickle|weights_only\s*=\s*False|allow_pickle\s*=\s*True|"
                        r"yaml\.load\(|yaml\.unsafe_load|yaml\.full_load|\bnp\.load\((?![^)]*"
                        r"allow_pickle=False)")
    hits = []
    for path in sorted(SRC.rglob("*.py")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if banned.search(line):
                hits.append(f"{path.relative_to(SRC)}:{n}: {line.strip()}")
    assert not hits, hits
    torch_loads = [str(p.relative_to(SRC)) for p in SRC.rglob("*.py")
                   if "torch.load(" in p.read_text()]
    assert torch_loads == ["legacy.py"]  # the one-time converter, with weights_only=True


def test_a_safetensors_file_whose_header_length_ends_in_0x80_is_not_taken_for_a_pickle(tmp_path):
    """Regression: a header length of 0x..80 made the file start with the pickle byte 0x80."""
    for pad in range(300):  # some metadata length gives a header length with low byte 0x80
        path = tmp_path / f"m{pad}.safetensors"
        tensorfile.save(path, {"x": np.zeros(3, np.float32), "pad": "a" * pad}, "panomap-test")
        if path.read_bytes()[:1] == b"\x80":
            break
    else:
        raise AssertionError("no padding gave a header length ending in 0x80")
    assert not tensorfile.is_legacy(path)
    assert tensorfile.load(path, "panomap-test")["pad"] == "a" * pad
