"""The category prior: a short-trained auto-decoder reconstructs a training car; save/resume."""

from __future__ import annotations

import pytest
import torch

from panomap.config import InstanceConfig, PriorConfig
from panomap.errors import DataError
from panomap.eval.metrics import reconstruction_metrics
from panomap.instance.fit import fit_latent, latent_mesh
from panomap.instance.prior import CarPrior, clamped_l1
from panomap.instance.sdf_samples import build_cache, load_cache, normalise_mesh
from panomap.instance.train_prior import resume_path, train_prior
from panomap.mesh.sample import sample_mesh_points
from panomap.sim.cars import make_car

ARCH = {"latent_dim": 16, "hidden_dim": 64, "num_layers": 4}


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    # Three clearly different training cars, so "reconstructs car 0" is not met by any car.
    shapes = [(f"car{i}", make_car(i, t).mesh) for i, t in enumerate(("sedan", "suv", "van"))]
    paths = build_cache(shapes, tmp_path_factory.mktemp("sdf"), 6000, progress=False)
    return shapes, load_cache(paths), [p.stem for p in paths]


def test_clamped_l1_saturates_at_delta() -> None:
    pred = torch.tensor([0.5, 0.05, -0.3])
    target = torch.tensor([0.2, 0.0, 0.0])
    assert torch.allclose(clamped_l1(pred, target, 0.1), torch.tensor([0.0, 0.05, 0.1]))


def test_short_trained_prior_reconstructs_a_training_car(samples, tmp_path) -> None:
    torch.set_num_threads(1)
    shapes, data, names = samples
    cfg = PriorConfig(epochs=600, shapes_per_batch=3, points_per_shape=1024, **ARCH,
                      decoder_learning_rate=5e-3, latent_learning_rate=1e-2)
    prior = train_prior(data, names, tmp_path / "p.safetensors", cfg, progress=False)
    hist = prior.info["loss_history"]
    assert hist[-1] < 0.2 * hist[0]
    cars = [normalise_mesh(mesh)[0] for _, mesh in shapes]
    surface = sample_mesh_points(cars[0], 1500, seed=3)
    # The latent alone: this test is about the prior, not the box's pose correction.
    fit = InstanceConfig(fit_iterations=60, fit_learning_rate=1e-2, fit_pose=False)
    z, _, _ = fit_latent(prior, surface, None, fit)
    mesh = latent_mesh(prior, z, 40)
    assert mesh is not None and mesh.volume > 0  # outward-facing faces
    pred = sample_mesh_points(mesh, 10000)
    cd = [reconstruction_metrics(pred, sample_mesh_points(c, 10000, seed=1), 0.02)["chamfer_l1_m"]
          for c in cars]
    # Unit-cube units: the car is 0.9 long, so 0.015 is about 7 cm on a 4.5 m car.
    # Two samplings of the same mesh are ~0.006 apart; the other two cars are >= 0.017 away.
    # manifold3d 4 tessellates the wheels a little differently (0.0130 vs 0.0125 with 3.5).
    assert cd[0] < 0.015
    assert cd[0] < 0.6 * min(cd[1:])


def test_prior_round_trips_and_training_resumes(samples, tmp_path) -> None:
    _, data, names = samples
    out = tmp_path / "p.safetensors"
    small = PriorConfig(epochs=2, shapes_per_batch=3, points_per_shape=256, **ARCH)
    first = train_prior(data, names, out, small, progress=False)
    assert resume_path(out).is_file()
    more = PriorConfig(epochs=4, shapes_per_batch=3, points_per_shape=256, **ARCH)
    resumed = train_prior(data, names, out, more, resume=True, progress=False)
    assert resumed.info["epochs_done"] == 4
    assert resumed.info["loss_history"][:2] == first.info["loss_history"]
    loaded = CarPrior.load(out)
    p = torch.rand(10, 3) - 0.5
    z = loaded.latents[:1].expand(10, -1)
    assert torch.allclose(loaded.decoder(z, p), resumed.decoder(z, p))
    assert loaded.names == names
    (tmp_path / "bad.pt").write_bytes(b"not a prior")
    with pytest.raises(DataError, match="bad.pt"):
        CarPrior.load(tmp_path / "bad.pt")
