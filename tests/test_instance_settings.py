"""The instance layer's settings take their defaults from the config tree and follow a run's
config: ``FitSettings``, ``BoxLimits``, ``PriorArch`` and ``PriorTraining`` have no defaults of
their own, ``panomap prior train`` trains what the prior section says, and the fits run on the
run's device."""

from __future__ import annotations

from dataclasses import fields

import pytest
import torch

from panomap.cli import main
from panomap.config import Config, with_assignments
from panomap.instance.extract import BoxLimits
from panomap.instance.fit import CONFIG_FIELDS, FitSettings
from panomap.instance.prior import PriorArch
from panomap.instance.train_prior import PriorTraining


def test_the_defaults_are_the_configs():
    cfg = Config()
    assert {f.name for f in fields(FitSettings)} == set(CONFIG_FIELDS)
    assert FitSettings() == FitSettings.from_config(cfg.instance)
    assert FitSettings().iterations == cfg.instance.fit_iterations
    assert FitSettings().max_points == cfg.instance.fit_max_points
    assert BoxLimits() == BoxLimits.from_config(cfg.instance)
    assert PriorArch() == PriorArch.from_config(cfg.prior)
    assert PriorArch().hidden_dim == cfg.prior.hidden_dim
    assert PriorTraining() == PriorTraining.from_config(cfg.prior)
    assert PriorTraining().epochs == cfg.prior.epochs


def test_a_changed_config_reaches_the_settings():
    cfg = with_assignments(Config(), [
        "instance.fit_iterations=7", "instance.fit_pose=false", "instance.fit_scale_sigma=0.05",
        "instance.min_width_m=1.9", "prior.hidden_dim=96", "prior.latent_dim=16",
        "prior.epochs=3", "prior.time_limit_min=2", "prior.decoder_learning_rate=0.01"])
    fit = FitSettings.from_config(cfg.instance)
    assert (fit.iterations, fit.refine_pose, fit.scale_sigma) == (7, False, 0.05)
    assert BoxLimits.from_config(cfg.instance).min_width_m == 1.9
    training = PriorTraining.from_config(cfg.prior)
    assert (training.epochs, training.time_limit_s, training.decoder_lr) == (3, 120.0, 0.01)
    assert (training.arch.hidden_dim, training.arch.latent_dim) == (96, 16)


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
    assert (training.arch.hidden_dim, training.arch.latent_sigma) == (72, 50.0)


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
