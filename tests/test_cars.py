"""The procedural car family: watertight, deterministic, plausibly sized, types that differ."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.sim.cars import CAR_TYPES, HELDOUT_SEED_BASE, make_car


@pytest.mark.parametrize("car_type", CAR_TYPES)
def test_car_is_a_single_watertight_solid_in_the_canonical_frame(car_type: str) -> None:
    car = make_car(3, car_type)
    mesh = car.mesh
    assert car.car_type == car_type
    assert mesh.is_watertight and mesh.is_volume
    assert mesh.body_count == 1
    lo, hi = mesh.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-6)  # stands on the ground
    assert (lo[0] + hi[0]) / 2 == pytest.approx(0.0, abs=1e-6)
    assert (lo[1] + hi[1]) / 2 == pytest.approx(0.0, abs=1e-6)
    assert np.allclose(car.size_m, mesh.extents)


def test_same_seed_same_car_and_different_seeds_differ() -> None:
    a, b, c = make_car(7), make_car(7), make_car(8)
    assert a.car_type == b.car_type
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)
    assert a.size_m != c.size_m
    held = make_car(HELDOUT_SEED_BASE + 1)
    assert held.mesh.is_watertight


def test_sizes_are_plausible_and_types_differ() -> None:
    sizes = {t: np.array([make_car(s, t).size_m for s in range(6)]) for t in CAR_TYPES}
    for arr in sizes.values():
        length, width, height = arr.T
        assert np.all((length > 3.5) & (length < 5.6))
        assert np.all((width > 1.6) & (width < 2.1))
        assert np.all((height > 1.3) & (height < 2.4))
        assert np.all(length > width) and np.all(width > 0.7 * height)
    # Vans are taller than SUVs, which are taller than sedans; hatchbacks are the shortest.
    mean = {t: a.mean(axis=0) for t, a in sizes.items()}
    assert mean["van"][2] > mean["suv"][2] > mean["sedan"][2]
    assert mean["hatchback"][0] < mean["sedan"][0]
    # A hatchback's roof reaches further back than a sedan's (two-box vs three-box).
    def rear_roof_x(car_type: str) -> float:
        mesh = make_car(0, car_type).mesh
        top = mesh.vertices[mesh.vertices[:, 2] > mesh.bounds[1][2] - 0.02]
        return float(top[:, 0].min() - mesh.bounds[0][0]) / float(mesh.extents[0])
    assert rear_roof_x("hatchback") < rear_roof_x("sedan")


def test_types_are_drawn_when_not_given() -> None:
    drawn = {make_car(s).car_type for s in range(40)}
    assert drawn == set(CAR_TYPES)
    with pytest.raises(ValueError):
        make_car(0, "tank")
