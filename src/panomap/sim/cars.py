"""A parametric family of watertight car meshes: sedan, hatchback, SUV and van, random under a seed.

Each car is the boolean union of a few convex pieces built with manifold3d (the library trimesh
uses for booleans): a lower body and a glasshouse (convex hulls of a side profile with chamfered
edges), wheel arches cut out of the body, and four wheels with hubs. A union of closed manifolds is
a closed manifold, so every car is watertight by construction, not by repair.

The frame is the car's own: forward +x, left +y, up +z, origin at the centre of the footprint on
the ground, metres. The same generator feeds the city simulator and trains the category prior, so
it imports nothing else from panomap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CAR_TYPES = ("sedan", "hatchback", "suv", "van")
# The city's parked cars use seeds from here on; the prior trains only on seeds below it, so the
# cars it is evaluated on are shapes it has never seen.
HELDOUT_SEED_BASE = 1_000_000

# Per type: (low, high) of uniform draws. Lengths in metres; fractions are of the car's length
# (x positions, measured from the front) or height (z positions).
_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "sedan": dict(length=(4.3, 4.95), width=(1.72, 1.88), height=(1.38, 1.52),
                  clear=(0.13, 0.18), wheel_r=(0.30, 0.34), belt=(0.58, 0.66),
                  nose=(0.50, 0.62), tail=(0.62, 0.74), a_base=(0.30, 0.36),
                  roof_f=(0.42, 0.48), roof_r=(0.66, 0.72), c_base=(0.80, 0.86),
                  tumble=(0.78, 0.86)),
    "hatchback": dict(length=(3.7, 4.3), width=(1.66, 1.80), height=(1.42, 1.56),
                      clear=(0.13, 0.18), wheel_r=(0.29, 0.33), belt=(0.56, 0.64),
                      nose=(0.50, 0.60), tail=(0.60, 0.72), a_base=(0.24, 0.30),
                      roof_f=(0.38, 0.44), roof_r=(0.82, 0.90), c_base=(0.95, 0.99),
                      tumble=(0.80, 0.88)),
    "suv": dict(length=(4.4, 4.95), width=(1.82, 2.0), height=(1.62, 1.86), clear=(0.19, 0.24),
                wheel_r=(0.35, 0.39), belt=(0.56, 0.62), nose=(0.64, 0.76), tail=(0.80, 0.90),
                a_base=(0.24, 0.29), roof_f=(0.34, 0.40), roof_r=(0.88, 0.94), c_base=(0.96, 0.99),
                tumble=(0.84, 0.91)),
    "van": dict(length=(4.6, 5.4), width=(1.88, 2.05), height=(1.9, 2.3), clear=(0.16, 0.21),
                wheel_r=(0.31, 0.35), belt=(0.42, 0.50), nose=(0.40, 0.52), tail=(0.86, 0.94),
                a_base=(0.10, 0.15), roof_f=(0.20, 0.26), roof_r=(0.95, 0.985),
                c_base=(0.975, 0.995), tumble=(0.90, 0.95)),
}
_WHEEL_SEGMENTS = 28


@dataclass(frozen=True)
class CarShape:
    """One generated car: a watertight mesh in the canonical car frame, its type and its size."""

    mesh: object  # trimesh.Trimesh; typed loosely so importing this module stays light
    car_type: str
    size_m: tuple[float, float, float]  # length, width, height of the mesh's bounding box
    seed: int


def _draw(rng: np.random.Generator, car_type: str) -> dict[str, float]:
    return {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in _RANGES[car_type].items()}


def _profile_hull(xz: np.ndarray, half_width: float, chamfer: float):
    """Convex hull of a side profile swept across the width, with its top edges chamfered inwards.

    ``xz`` (K, 2) are profile points; the lowest ones keep the full half-width and higher ones lose
    up to ``chamfer`` of it, which rounds the shoulder line as real bodies do.
    """
    from manifold3d import Manifold

    z_lo, z_hi = xz[:, 1].min(), xz[:, 1].max()
    t = (xz[:, 1] - z_lo) / max(z_hi - z_lo, 1e-6)
    hw = half_width - chamfer * t**2
    pts = [[x, s * w, z] for (x, z), w in zip(xz, hw, strict=True) for s in (-1.0, 1.0)]
    return Manifold.hull_points(np.asarray(pts, dtype=np.float64))


def _wheel(radius: float, width: float, x: float, y: float):
    """A tyre: a cylinder along y standing on the ground at (x, y)."""
    tyre = _cylinder(width, radius, _WHEEL_SEGMENTS)
    return tyre.rotate([90.0, 0.0, 0.0]).translate([x, y, radius])


def _body_and_cabin(p: dict[str, float], car_type: str):
    L, W, H = p["length"], p["width"], p["height"]
    clear, belt_z = p["clear"], p["belt"] * H
    front, rear = L / 2.0, -L / 2.0
    nose_z = clear + p["nose"] * (belt_z - clear)
    tail_z = clear + p["tail"] * (belt_z - clear)
    x_at = lambda frac: front - frac * L  # noqa: E731  (fractions are measured from the front)
    hood_end = x_at(p["a_base"])
    # Lower body side profile, front to back: bumper, hood line, beltline, deck, rear bumper.
    body = np.array([
        [front - 0.10, clear], [front, clear + 0.12], [front, nose_z],
        [front - 0.25, nose_z + 0.06],
        [hood_end, belt_z], [x_at(p["c_base"]), belt_z], [rear + 0.08, tail_z],
        [rear, tail_z - 0.05], [rear, clear + 0.10], [rear + 0.12, clear],
    ])
    if car_type == "sedan":  # three-box: the trunk deck sits a little below the beltline
        body[5, 1] = belt_z - 0.02
    cabin_hw = p["tumble"] * W / 2.0
    cabin = np.array([
        [hood_end, belt_z - 0.02], [x_at(p["roof_f"]), H], [x_at(p["roof_r"]), H],
        [x_at(p["c_base"]), belt_z - 0.02],
    ])
    body_m = _profile_hull(body, W / 2.0, 0.10)
    cabin_m = _profile_hull(cabin, W / 2.0 * 0.97, W / 2.0 * 0.97 - cabin_hw)
    return body_m, cabin_m


def _assemble(p: dict[str, float], car_type: str):
    from manifold3d import Manifold

    L, W = p["length"], p["width"]
    r = p["wheel_r"]
    tyre_w = 0.20 + 0.03 * (r - 0.29) / 0.1
    overhang_f = 0.18 * L if car_type != "van" else 0.14 * L
    overhang_r = 0.20 * L if car_type == "sedan" else 0.16 * L
    axles = (L / 2.0 - overhang_f, -L / 2.0 + overhang_r)
    wheel_y = W / 2.0 - tyre_w / 2.0 - 0.02
    body, cabin = _body_and_cabin(p, car_type)
    # Arches are cut only from the outer part of each side, so the body keeps its floor; an axle
    # joins each wheel pair through the body so the car is one connected solid.
    arch_w = tyre_w + 0.12
    arches = [
        _cylinder(arch_w, r + 0.05, _WHEEL_SEGMENTS)
        .rotate([90.0, 0.0, 0.0]).translate([x, s * (W / 2.0 - arch_w / 2.0 + 0.06), r])
        for x in axles for s in (-1.0, 1.0)
    ]
    body = body - Manifold.batch_boolean(arches, _union_op())
    wheels = [_wheel(r, tyre_w, x, s * wheel_y) for x in axles for s in (-1.0, 1.0)]
    axle_pieces = [
        _cylinder(2.0 * wheel_y, 0.07, 12)
        .rotate([90.0, 0.0, 0.0]).translate([x, 0.0, r])
        for x in axles
    ]
    return Manifold.batch_boolean([body, cabin, *wheels, *axle_pieces], _union_op())


def _cylinder(height: float, radius: float, segments: int):
    """A centred z-cylinder. Positional arguments, because manifold3d 4 renamed the keyword
    ``circular_segments`` to ``quality``; the positions are the same in 3.x and 4.x."""
    from manifold3d import Manifold

    return Manifold.cylinder(height, radius, -1.0, segments, True)


def _union_op():
    from manifold3d import OpType

    return OpType.Add


def make_car(seed: int, car_type: str | None = None) -> CarShape:
    """A random watertight car under ``seed``; the type is drawn too unless given."""
    import trimesh

    if car_type is not None and car_type not in CAR_TYPES:
        raise ValueError(f"car_type must be one of {', '.join(CAR_TYPES)}, not '{car_type}'")
    rng = np.random.default_rng([int(seed), 0xCA7])
    drawn = CAR_TYPES[int(rng.integers(len(CAR_TYPES)))]
    car_type = car_type or drawn
    params = _draw(rng, car_type)
    solid = _assemble(params, car_type)
    out = solid.to_mesh()
    mesh = trimesh.Trimesh(
        vertices=np.asarray(out.vert_properties[:, :3], dtype=np.float64),
        faces=np.asarray(out.tri_verts, dtype=np.int64),
        process=True,
    )
    # Put the footprint centre on the origin exactly (the profile is not symmetric front/back).
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])
    size = tuple(float(v) for v in mesh.extents)
    return CarShape(mesh=mesh, car_type=car_type, size_m=size, seed=int(seed))
