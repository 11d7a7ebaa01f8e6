"""Impossible CLI options stop with one sentence and exit 2, before any work starts."""

from __future__ import annotations

import pytest

from panomap.cli import main


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["baseline", "tsdf", "DATA", "--voxel-m", "0"], "--voxel-m must be positive"),
        (["map", "DATA", "--out", "RUN", "--resume", "--max-scans", "3"], "drop --config, --set"),
        (["map", "DATA", "--resume"], "name it with --out RUN"),
        (["map", "DATA", "--set", "train.num_threads"], "write section.key=value"),
        (["map", "DATA", "--set", "trian.num_threads=2"], "did you mean 'train'"),
        (["map", "DATA", "--set", "train.num_thread=2"], "did you mean 'num_threads'"),
        (["demo", "--preset", "city"], "not 'city'"),
        (["mesh", "RUN"], "does not exist"),
    ],
)
def test_impossible_options_exit_2_with_one_sentence(tmp_path, capsys, argv, needle):
    argv = [str(tmp_path / a) if a in ("DATA", "RUN") else a for a in argv]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_version_prints_the_package_version(capsys):
    from panomap import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"panomap {__version__}"


def test_map_refuses_a_trained_run_unless_overwrite(tmp_path, tiny_city, capsys):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("scene_model.safetensors", "scene_model.pt"):  # this format and the old one
        (run / name).write_bytes(b"old")
        with pytest.raises(SystemExit) as exc:
            main(["map", str(tiny_city), "--out", str(run)])
        assert exc.value.code == 2
        assert "--overwrite" in capsys.readouterr().err
        assert (run / name).read_bytes() == b"old"
        (run / name).unlink()


def test_demo_resume_without_out_and_no_latest_refuses(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--resume"])
    assert exc.value.code == 2
    assert "results/latest" in capsys.readouterr().err


def _leaves(cmd, path=()):
    subs = getattr(cmd, "commands", None)
    if not subs:
        yield path, cmd
        return
    for name, sub in subs.items():
        yield from _leaves(sub, (*path, name))


def test_every_option_has_help_and_no_flag_reads_bool(capsys):
    from panomap.cli import command

    root = command()
    for path, cmd in _leaves(root):
        for p in cmd.params:
            assert p.param_type_name == "argument" or p.help, f"{' '.join(path)} {p.name}"
        with pytest.raises(SystemExit):
            main([*path, "--help"])
        assert "<bool>" not in capsys.readouterr().out, " ".join(path)
