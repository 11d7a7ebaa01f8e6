"""Config: YAML keys are field names, typos name the closest key, dump round-trips."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from panomap.config import Config, config_from_dict, dump_config, load_config, with_overrides
from panomap.errors import ConfigError


@pytest.mark.parametrize(
    ("data", "expect"),
    [
        ({"data": {"max_rang_m": 3}}, "unknown key 'data.max_rang_m'; did you mean 'max_range_m'?"),
        ({"dat": {}}, "unknown key 'dat'; did you mean 'data'?"),
        ({"train": {"learning_rte": 1e-3}}, "did you mean 'learning_rate'?"),
    ],
)
def test_unknown_key_names_the_closest(data, expect):
    with pytest.raises(ConfigError) as err:
        config_from_dict(data)
    assert expect in str(err.value)


def test_unknown_key_far_from_everything_lists_valid_keys():
    with pytest.raises(ConfigError, match="valid keys are .*max_range_m"):
        config_from_dict({"data": {"zzzzzz": 1}})


def test_invalid_values_name_the_key():
    with pytest.raises(ConfigError, match="'data.max_range_m' is invalid"):
        config_from_dict({"data": {"max_range_m": -1}})
    with pytest.raises(ConfigError, match="must be 1"):
        config_from_dict({"sampling": {"off_surface_global": 0.9}})


def test_overrides_are_validated_and_keep_the_rest():
    cfg = load_config("cpu")
    new = with_overrides(cfg, "--threshold-m", eval={"threshold_m": 0.3})
    assert new.eval.threshold_m == 0.3 and cfg.eval.threshold_m == 0.5
    assert new.model_dump(exclude={"eval"}) == cfg.model_dump(exclude={"eval"})
    with pytest.raises(ConfigError, match=r"--threshold-m: 'eval.threshold_m' is invalid"):
        with_overrides(cfg, "--threshold-m", eval={"threshold_m": -1.0})
    with pytest.raises(ConfigError, match=r"demo: unknown key 'evl'; did you mean 'eval'\?"):
        with_overrides(cfg, "demo", evl={"threshold_m": 0.3})


def test_yaml_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("data:\n  min_rang_m: 2\n")
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert str(bad) in str(err.value) and "'min_range_m'" in str(err.value)
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="must hold a mapping"):
        load_config(bad)
    bad.write_text("data: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)
    bad.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")  # a binary file given as the config
    with pytest.raises(ConfigError, match="bad.yaml: is not valid YAML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="no such config file or preset"):
        load_config(tmp_path / "missing.yaml")


def test_partial_yaml_overrides_only_its_keys(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("data:\n  max_range_m: 40.0\n")
    cfg = load_config(path)
    assert cfg.data.max_range_m == 40.0
    assert cfg.data.min_range_m == Config().data.min_range_m


def test_dump_round_trips_through_load(tmp_path):
    cfg = config_from_dict({"data": {"max_range_m": 33.0}, "train": {"seed": 7}})
    path = tmp_path / "dumped.yaml"
    text = dump_config(cfg, path)
    assert path.read_text() == text
    assert load_config(path) == cfg
    assert yaml.safe_load(text)["data"]["max_range_m"] == 33.0


def test_cli_config_dump_writes_loadable_defaults(tmp_path):
    out = tmp_path / "defaults.yaml"
    res = subprocess.run([sys.executable, "-m", "panomap.cli", "config", "dump", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert load_config(out) == Config()
    res = subprocess.run([sys.executable, "-m", "panomap.cli", "config", "dump"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0 and config_from_dict(yaml.safe_load(res.stdout)) == Config()


def test_the_defaults_are_the_cpu_preset_and_files_list_what_differs(tmp_path):
    assert Config() == load_config("cpu") == load_config(None)
    small = tmp_path / "small.yaml"
    small.write_text("model:\n  hidden_dim: 64\n")
    cfg = load_config(small)
    assert cfg.model.hidden_dim == 64
    assert cfg.model_dump(exclude={"model"}) == Config().model_dump(exclude={"model"})
    assert cfg.model.num_frequencies == Config().model.num_frequencies


def test_one_tree_holds_every_section():
    assert {"data", "model", "sampling", "loss", "train", "mesh", "eval", "instance", "prior",
            "sim"} <= set(Config.model_fields)
    dumped = yaml.safe_load(dump_config(Config()))
    assert set(dumped) == set(Config.model_fields)


def test_set_assignments_are_typed_and_checked():
    from panomap.config import with_assignments

    cfg = with_assignments(Config(), ["train.num_threads=2", "mesh.mask_distance_m=null",
                                      "eval.prbonn_thresholds_m=[0.05, 0.1]", "sim.preset=tiny"])
    assert cfg.train.num_threads == 2 and cfg.mesh.mask_distance_m is None
    assert cfg.eval.prbonn_thresholds_m == (0.05, 0.1) and cfg.sim.preset == "tiny"
    with pytest.raises(ConfigError, match="'train.num_threads' is invalid"):
        with_assignments(Config(), ["train.num_threads=zero"])
    with pytest.raises(ConfigError, match="section.key=value"):
        with_assignments(Config(), ["num_threads=2"])


def _leaves(dumped: dict, prefix: str = "") -> dict:
    """Every field of a dumped config as ``section.key: value``."""
    out = {}
    for key, value in dumped.items():
        if isinstance(value, dict):
            out |= _leaves(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_every_default_field_is_the_preset_and_the_section_class():
    preset = _leaves(load_config("cpu").model_dump())
    assert preset == _leaves(Config().model_dump()) == _leaves(load_config(None).model_dump())
    for name, field in Config.model_fields.items():
        section = _leaves(field.annotation().model_dump(), f"{name}.")
        assert section == {k: v for k, v in preset.items() if k.startswith(f"{name}.")}, name
        # A section given in part keeps the defaults for every field it does not name.
        first = next(iter(field.annotation.model_fields))
        partial = Config(**{name: {first: getattr(Config(), name).__dict__[first]}})
        assert _leaves(partial.model_dump()) == preset, name
    assert len(preset) >= 150  # every leaf is compared, not an empty dict
    given = Config(model={"hidden_dim": 32})
    assert given.model.hidden_dim == 32 and given.model.encoding == Config().model.encoding


def test_the_default_preset_file_sets_nothing():
    from panomap.config import CONFIG_DIR

    assert yaml.safe_load((CONFIG_DIR / "cpu.yaml").read_text()) in (None, {})
    assert Config().mesh.resolution_m == load_config("cpu").mesh.resolution_m
