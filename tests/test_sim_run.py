"""Running the simulator: determinism, resuming, the CLI and its preview."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import panomap.io.semantic_kitti as sk
from panomap.cli import main
from panomap.sim import simulate


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_same_seed_gives_identical_bytes(tmp_path: Path):
    a = _files(simulate("tiny", 5, tmp_path / "a", num_scans=2))
    b = _files(simulate("tiny", 5, tmp_path / "b", num_scans=2))
    assert a.keys() == b.keys()
    assert "sequences/00/velodyne/000001.bin" in a and "ground_truth/mesh.ply" in a
    for name in a:
        assert a[name] == b[name], name
    c = _files(simulate("tiny", 6, tmp_path / "c", num_scans=2))
    assert c["ground_truth/mesh.ply"] != a["ground_truth/mesh.ply"]


def test_an_interrupted_run_resumes_to_the_same_bytes(tmp_path: Path, monkeypatch):
    whole = _files(simulate("tiny", 3, tmp_path / "whole", num_scans=4, checkpoint_every=2))
    real_write = sk.write_scan

    def failing_write(seq_dir, index, *args, **kwargs):
        if index == 3:
            raise KeyboardInterrupt("simulated interruption")
        return real_write(seq_dir, index, *args, **kwargs)

    monkeypatch.setattr(sk, "write_scan", failing_write)
    with pytest.raises(KeyboardInterrupt):
        simulate("tiny", 3, tmp_path / "cut", num_scans=4, checkpoint_every=2)
    assert (tmp_path / "cut" / "ground_truth" / "progress.npz").is_file()
    monkeypatch.setattr(sk, "write_scan", real_write)
    resumed = _files(simulate("tiny", 3, tmp_path / "cut", num_scans=4, checkpoint_every=2))
    assert resumed == whole


def test_cli_writes_a_dataset_and_a_preview(tmp_path: Path, capsys):
    out = tmp_path / "cli"
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", "--preset", "tiny", "--seed", "2", "--scans", "2", "--out", str(out),
              "--preview"])
    assert exit_.value.code == 0
    png = out / "preview.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from matplotlib.image import imread

    img = imread(png)
    assert img.shape[0] > 400 and np.unique(img.reshape(-1, img.shape[2]), axis=0).shape[0] > 10
    assert "ground-truth points" in capsys.readouterr().out


def test_cli_rejects_an_unknown_preset(tmp_path: Path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", "--preset", "huge", "--out", str(tmp_path / "x")])
    assert exit_.value.code == 2
    assert "huge" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_bad_seed_and_bad_output_folder_are_one_sentence_errors(tmp_path: Path):
    from panomap.errors import ConfigError, DataError

    with pytest.raises(ConfigError, match="seed"):
        simulate("tiny", -1, tmp_path / "neg", num_scans=1)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(DataError, match="not a folder"):
        simulate("tiny", 1, blocker, num_scans=1)


def test_a_shorter_rerun_leaves_no_scans_without_poses(tmp_path: Path):
    from panomap.io import open_dataset

    out = tmp_path / "rerun"
    simulate("tiny", 4, out, num_scans=3)
    simulate("tiny", 4, out, num_scans=2)
    ds = open_dataset(out)
    assert len(ds) == 2 and len(ds.poses) == 2


def test_too_many_scans_for_a_small_city_is_a_config_error(tmp_path: Path):
    from panomap.errors import ConfigError

    with pytest.raises(ConfigError, match="too small"):
        simulate("tiny", 1, tmp_path / "long", num_scans=200)
    assert not (tmp_path / "long").exists()
