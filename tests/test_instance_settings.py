"""The instance layer takes its settings from the config tree and follows a run's config: the
fits and the boxes take the instance section itself, ``PriorArch`` has no defaults of its own,
``panomap prior train`` trains what the prior section says, and the fits run on the run's
device. No dataclass copies a config section's fields."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import torch

import panomap
from panomap.cli import main
from panomap.config import Config, with_assignments
from panomap.instance.prior import PriorArch


def test_the_defaults_are_the_configs():
    cfg = Config()
    assert PriorArch() == PriorArch.from_config(cfg.prior)
    assert PriorArch().hidden_dim == cfg.prior.hidden_dim


def _dataclass_fields(tree: ast.Module) -> dict[str, set[str]]:
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and any(
                "dataclass" in ast.unparse(d) for d in node.decorator_list):
            out[node.name] = {s.target.id for s in node.body
                              if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)}
    return out


def test_no_dataclass_copies_a_config_section():
    sections = {name: set(field.annotation.model_fields)
                for name, field in Config.model_fields.items()}
    copies = []
    for path in Path(panomap.__file__).parent.rglob("*.py"):
        for cls, names in _dataclass_fields(ast.parse(path.read_text())).items():
            for section, fields in sections.items():
                shared = names & fields
                # PriorArch is the saved prior's architecture, read back from the prior file;
                # TileGrid is the geometry of one map's tiles, recorded in its tiles.json.
                if len(shared) >= 3 and cls not in ("PriorArch", "TileGrid"):
                    copies.append(f"{path.name}:{cls} repeats {section}.{sorted(shared)}")
    assert not copies, copies
    from panomap.instance import extract, fit

    assert not hasattr(fit, "FitSettings") and not hasattr(extract, "BoxLimits")


def test_a_changed_config_reaches_the_settings():
    cfg = with_assignments(Config(), ["prior.hidden_dim=96", "prior.latent_dim=16"])
    arch = PriorArch.from_config(cfg.prior)
    assert (arch.hidden_dim, arch.latent_dim) == (96, 16)


def test_prior_train_follows_the_config(tmp_path, monkeypatch):
    import panomap.instance.sdf_samples as samples
    import panomap.instance.shapes as shapes
    import panomap.instance.train_prior as train_prior

    seen = {}

    def fake_train(data, names, out, training, resume=False):
        seen["training"] = training
        raise SystemExit(0)  # stop before the summary table, which needs a trained prior

    monkeypatch.setattr(shapes, "training_shapes", lambda cars, n: (seen.update(shapes=n), [])[1])
    monkeypatch.setattr(samples, "build_cache", lambda shp, cache, n: [tmp_path / "a.npz",
                                                                       tmp_path / "b.npz"])
    monkeypatch.setattr(samples, "load_cache", lambda paths: None)
    monkeypatch.setattr(train_prior, "train_prior", fake_train)
    with pytest.raises(SystemExit):
        main(["prior", "train", "--out", str(tmp_path / "p.safetensors"), "--set",
              "prior.epochs=5", "--set", "prior.hidden_dim=72", "--set", "prior.shapes=4",
              "--set", "prior.latent_sigma=50"])
    training = seen["training"]
    assert seen["shapes"] == 4 and training.epochs == 5
    assert (training.hidden_dim, training.latent_sigma) == (72, 50.0)


def test_instances_get_the_runs_config_and_device(tmp_path, monkeypatch):
    import panomap.instance.pipeline as pipeline
    from panomap.run import Run

    seen = {}
    monkeypatch.setattr(pipeline, "run_instances", lambda root, dataset, cfg, keyframe_every,
                        cars=None, progress=True, device="cpu": seen.update(
                            cfg=cfg, every=keyframe_every, device=device))
    cfg = with_assignments(Config(), ["instance.fit_iterations=9", "train.device=cpu",
                                      "sampling.keyframe_every=4"])
    Run.create(tmp_path / "run", cfg).complete_instances(dataset=object())
    assert seen["cfg"].fit_iterations == 9 and seen["every"] == 4
    assert seen["device"] == torch.device("cpu")
