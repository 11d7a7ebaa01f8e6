"""The procedural car family: watertight, deterministic, plausibly sized, types that differ."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.sim.cars import (
    CAR_TYPES,
    HELDOUT_SEED_BASE,
    make_car,
    make_primitive_car,
    type_for_seed,
)


def _check_solid(car) -> None:
    mesh = car.mesh
    assert mesh.is_watertight and mesh.is_volume
    assert mesh.body_count == 1
    lo, hi = mesh.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-6)  # stands on the ground
    assert (lo[0] + hi[0]) / 2 == pytest.approx(0.0, abs=1e-6)
    assert (lo[1] + hi[1]) / 2 == pytest.approx(0.0, abs=1e-6)
    assert np.allclose(car.size_m, mesh.extents)


@pytest.mark.parametrize("car_type", CAR_TYPES)
def test_car_is_a_single_watertight_solid_in_the_canonical_frame(car_type: str) -> None:
    for seed in range(4):  # seed 0 carries a roof box where the type allows one
        car = make_car(seed, car_type)
        assert car.car_type == car_type
        _check_solid(car)


def test_primitive_cars_are_watertight_boxes_on_wheels() -> None:
    for seed in range(6):
        car = make_primitive_car(seed)
        assert car.car_type == "primitive"
        _check_solid(car)
    assert make_primitive_car(0).size_m != make_primitive_car(1).size_m


def test_same_seed_same_car_and_different_seeds_differ() -> None:
    a, b, c = make_car(7), make_car(7), make_car(8)
    assert a.car_type == b.car_type == type_for_seed(7)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)
    assert a.size_m != c.size_m
    held = make_car(HELDOUT_SEED_BASE + 1)
    assert held.mesh.is_watertight


def test_sizes_are_plausible_and_types_differ() -> None:
    sizes = {t: np.array([make_car(s, t).size_m for s in range(1, 7)]) for t in CAR_TYPES}
    for t, arr in sizes.items():
        length, width, height = arr.T
        assert np.all((length > 3.5) & (length < 6.7)), t
        assert np.all((width > 1.6) & (width < 2.3)), t
        assert np.all((height > 1.3) & (height < 3.0)), t
        assert np.all(length > width) and np.all(width > 0.6 * height), t
    mean = {t: a.mean(axis=0) for t, a in sizes.items()}
    # Trucks are the tallest and longest; vans are taller than SUVs, which are taller than sedans;
    # hatchbacks are the shortest.
    assert mean["truck"][2] > mean["van"][2] > mean["suv"][2] > mean["sedan"][2]
    assert mean["truck"][0] == max(m[0] for m in mean.values())
    assert mean["hatchback"][0] == min(m[0] for m in mean.values())

    def rear_roof_x(car_type: str, seed: int = 1) -> float:
        mesh = make_car(seed, car_type).mesh
        top = mesh.vertices[mesh.vertices[:, 2] > mesh.bounds[1][2] - 0.02]
        return float(top[:, 0].min() - mesh.bounds[0][0]) / float(mesh.extents[0])

    # Two-box roofs reach further back than a three-box sedan's; a pickup's cab ends half-way.
    assert rear_roof_x("hatchback") < rear_roof_x("sedan")
    assert rear_roof_x("estate") < rear_roof_x("sedan")
    assert rear_roof_x("pickup") > 0.4


def test_pickup_bed_is_open_and_roof_boxes_appear() -> None:
    car = make_car(1, "pickup").mesh
    L, H = car.extents[0], car.extents[2]
    # The middle of the bed, just below the walls' tops, is outside the solid; the cab is not.
    import igl

    probe = np.array([[-0.3 * L, 0.0, 0.5 * H], [0.2 * L, 0.0, 0.5 * H]])
    winding = igl.fast_winding_number(np.asarray(car.vertices), np.asarray(car.faces), probe)
    assert winding[0] < 0.5 < winding[1]
    heights = [make_car(s, "sedan").size_m[2] for s in range(40)]
    assert max(heights) > 1.6 > min(heights)  # some sedans carry a roof box, most do not


def test_types_are_drawn_when_not_given() -> None:
    drawn = {make_car(s).car_type for s in range(60)}
    assert drawn == set(CAR_TYPES)
    with pytest.raises(ValueError):
        make_car(0, "tank")
