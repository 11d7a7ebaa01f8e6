"""Bounds before allocation: a crafted model config in a shared map, or a mistyped mesh
resolution in its config.yaml, is one sentence and exit 2 within seconds, not gigabytes.

The crafted maps are loaded under a 4 GB address-space limit: building any of them would need
more, so passing here means that nothing was built before the config was checked.
"""

from __future__ import annotations

import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from panomap.config import ModelConfig, config_from_dict
from panomap.errors import ConfigError
from panomap.io import tensorfile
from panomap.scene.checkpoint import SCENE_MODEL_KIND, SCENE_MODEL_NAME

PANOMAP = [sys.executable, "-m", "panomap.cli"]
CAP = 4 << 30


def _capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))


def _craft(street_run: Path, tmp: Path, **model) -> Path:
    run = tmp / "run"
    shutil.copytree(street_run, run)
    path = run / SCENE_MODEL_NAME
    blob = tensorfile.load(path, SCENE_MODEL_KIND)
    blob["model_config"].update(model)
    tensorfile.save(path, blob, SCENE_MODEL_KIND)
    return run


def _one_sentence(res: subprocess.CompletedProcess, *names: str) -> str:
    err = " ".join(res.stderr.split())
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in err and err.count(". ") == 0, err
    assert all(n in err for n in names), err
    return err


@pytest.mark.parametrize("model", [
    {"hidden_dim": 40000},  # 6.4 GB before this check
    {"grid_levels": 100000, "encoding": "hash_grid"},  # 52 GB
    {"num_hidden_layers": 10**7},  # 5.4 GB RSS after 96 s
    # Over the MLP budget (4 GiB of weights), though each field is inside its own bound.
    {"hidden_dim": 4096, "num_hidden_layers": 32, "semantic_hidden_dim": 4096,
     "semantic_num_hidden_layers": 32},
    # Inside every bound, but 512 MiB of MLPs that the file's tensors do not hold.
    {"hidden_dim": 4096, "num_hidden_layers": 4, "semantic_hidden_dim": 4096,
     "semantic_num_hidden_layers": 4},
    # Inside the bounds, a 1 GiB grid table the file does not hold (Fourier weights).
    {"encoding": "sparse_grid", "grid_levels": 16, "grid_log2_table_size": 24},
])
def test_a_crafted_model_config_is_refused_before_anything_is_built(street_run, tmp_path, model):
    run = _craft(street_run, tmp_path, **model)
    t0 = time.perf_counter()
    res = subprocess.run([*PANOMAP, "mesh", str(run), "-q"], preexec_fn=_capped,
                         capture_output=True, text=True, timeout=120)
    seconds = time.perf_counter() - t0
    rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    _one_sentence(res, SCENE_MODEL_NAME)
    print(f"{model}: refused in {seconds:.1f} s, peak RSS of any child so far {rss_mb:.0f} MB")
    assert seconds < 60  # the interpreter and torch take most of it on a loaded 2-core machine
    assert not (run / "mesh" / "scene.ply").exists()


def test_every_size_field_of_the_model_config_has_an_upper_bound():
    sizes = [name for name, f in ModelConfig.model_fields.items() if f.annotation is int]
    assert {"hidden_dim", "num_hidden_layers", "grid_levels", "num_frequencies",
            "grid_log2_table_size"} <= set(sizes)
    for name in sizes:
        bounded = [m for m in ModelConfig.model_fields[name].metadata if hasattr(m, "le")]
        assert bounded, f"model.{name} has no upper bound"
        with pytest.raises(ConfigError, match=f"'model.{name}'"):
            config_from_dict({"model": {name: bounded[0].le + 1}}, "x.yaml")


def test_mlps_above_their_budget_are_refused_in_the_config():
    with pytest.raises(ConfigError, match="'model' is invalid.*above the bound of 134,217,728"):
        config_from_dict({"model": {"hidden_dim": 4096, "num_hidden_layers": 9}}, "x.yaml")
    config_from_dict({"model": {"hidden_dim": 4096, "num_hidden_layers": 4,
                                "semantic_hidden_dim": 4096, "semantic_num_hidden_layers": 4}})


def test_a_grid_table_above_its_budget_is_refused_in_the_config():
    with pytest.raises(ConfigError, match="grid_log2_table_size"):
        config_from_dict({"model": {"encoding": "hash_grid", "grid_levels": 32,
                                    "grid_log2_table_size": 24, "grid_features_per_level": 16}})
    # The same numbers are no concern for an encoding that has no grid.
    config_from_dict({"model": {"encoding": "fourier", "grid_levels": 32,
                                "grid_log2_table_size": 24, "grid_features_per_level": 16}})


def test_a_mesh_resolution_above_the_node_budget_names_the_key(street_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(street_run, run)
    doc = yaml.safe_load((run / "config.yaml").read_text())
    doc["mesh"]["resolution_m"] = 0.0001
    (run / "config.yaml").write_text(yaml.safe_dump(doc))
    t0 = time.perf_counter()
    res = subprocess.run([*PANOMAP, "mesh", str(run), "-q"], preexec_fn=_capped,
                         capture_output=True, text=True, timeout=120)
    err = _one_sentence(res, "mesh.resolution_m", "0.0001")
    assert time.perf_counter() - t0 < 60, err
    assert not (run / "mesh" / "scene.ply").exists()


@pytest.mark.parametrize("arch", [{"num_layers": 10**7}, {"hidden_dim": 40000}])
def test_a_crafted_prior_architecture_is_refused_before_it_is_built(tmp_path, arch):
    import panomap
    from panomap.errors import DataError
    from panomap.instance.prior import PRIOR_KIND, CarPrior

    shipped = Path(panomap.__file__).parent / "priors" / "car.safetensors"
    blob = tensorfile.load(shipped, PRIOR_KIND)
    blob["arch"].update(arch)
    path = tmp_path / "car.safetensors"
    tensorfile.save(path, blob, PRIOR_KIND)
    t0 = time.perf_counter()
    with pytest.raises(DataError, match="car.safetensors"):
        CarPrior.load(path)
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize("encoding", ["hash_grid", "sparse_grid"])
def test_a_fresh_process_that_checks_a_grid_model_can_still_query_it(tmp_path, encoding):
    """The check builds the model on the meta device; a grid module first imported inside
    that block once made its corner table a meta tensor, and every later query failed."""
    import numpy as np
    import torch

    from panomap.scene.checkpoint import save_scene_model
    from panomap.scene.model import SceneModel
    from panomap.scene.normalize import make_normalizer

    cfg = ModelConfig(encoding=encoding, grid_log2_table_size=10, grid_levels=4)
    norm = make_normalizer((-10.0, -10.0, -2.0), (10.0, 10.0, 4.0), np.eye(4)[None], 10.0)
    model = SceneModel(cfg, norm.half_extent_m)
    if encoding == "sparse_grid":
        model.encoding.allocate(torch.zeros(4, 3), torch.ones(4, 3))
    save_scene_model(tmp_path, model, cfg.model_dump(mode="json"), norm.state_dict(),
                     np.zeros((4, 3), np.float32), np.ones(4, np.uint8))
    code = ("import sys, numpy as np; from panomap.scene import SceneMap; "
            "print(SceneMap.load(sys.argv[1]).sdf(np.zeros((3, 3))).shape)")
    res = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.strip() == "(3,)", res.stderr
