"""A parametric family of watertight car meshes in seven named types, random under a seed.

Types: sedan (three-box), hatchback and estate (two-box), SUV, van (one-box), pickup (cab and an
open bed) and small truck (cab and a cargo box). Within a type the draws vary the length, width,
height, bonnet length, beltline, glasshouse, overhangs, wheel size and ground clearance, and some
cars carry a roof box. The types are kept apart so a prior can be trained with whole types held
out. :func:`make_primitive_car` builds a deliberately different family (a body box, a cabin box
and four cylinder wheels) for measuring how a prior does beyond its own family.

Each car is the boolean union of a few convex pieces built with manifold3d (the library trimesh
uses for booleans): a lower body and a glasshouse (convex hulls of a side profile with chamfered
edges), wheel arches cut out of the body, and four wheels. A union of closed manifolds is a
closed manifold, so every car is watertight by construction, not by repair.

The frame is the car's own: forward +x, left +y, up +z, origin at the centre of the footprint on
the ground, metres. The same generator feeds the city simulator and trains the category prior, so
it imports nothing else from panomap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CAR_TYPES = ("sedan", "hatchback", "estate", "suv", "van", "pickup", "truck")
# The city's parked cars use seeds from here on; the prior trains only on seeds below it, so the
# cars it is evaluated on are shapes it has never seen.
HELDOUT_SEED_BASE = 1_000_000
# Bumped whenever a seed's car changes, so caches of samples of the old shapes are not reused.
FAMILY_VERSION = 2

# Per type: (low, high) of uniform draws. Lengths in metres; fractions are of the car's length
# (x positions, measured from the front) or height (z positions). a_base is where the windscreen
# meets the bonnet (the bonnet length), roof_f/roof_r the ends of the roof, c_base where the rear
# window meets the deck, over_f/over_r the axles' distances from the ends, chamfer the rounding
# of the shoulders.
_COMMON = dict(chamfer=(0.06, 0.14), nose=(0.45, 0.65), tumble=(0.78, 0.90))
_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "sedan": dict(length=(4.2, 5.1), width=(1.70, 1.90), height=(1.36, 1.52),
                  clear=(0.12, 0.19), wheel_r=(0.29, 0.36), belt=(0.56, 0.66),
                  tail=(0.62, 0.76), a_base=(0.26, 0.40), roof_f=(0.40, 0.50),
                  roof_r=(0.64, 0.72), c_base=(0.78, 0.86), over_f=(0.17, 0.21),
                  over_r=(0.19, 0.23)),
    "hatchback": dict(length=(3.6, 4.4), width=(1.64, 1.82), height=(1.40, 1.58),
                      clear=(0.12, 0.19), wheel_r=(0.28, 0.34), belt=(0.54, 0.64),
                      tail=(0.60, 0.74), a_base=(0.20, 0.32), roof_f=(0.36, 0.46),
                      roof_r=(0.78, 0.90), c_base=(0.93, 0.99), over_f=(0.16, 0.20),
                      over_r=(0.14, 0.18)),
    "estate": dict(length=(4.4, 5.0), width=(1.74, 1.90), height=(1.42, 1.56),
                   clear=(0.12, 0.19), wheel_r=(0.30, 0.35), belt=(0.56, 0.64),
                   tail=(0.66, 0.80), a_base=(0.26, 0.36), roof_f=(0.40, 0.47),
                   roof_r=(0.86, 0.93), c_base=(0.95, 0.99), over_f=(0.17, 0.20),
                   over_r=(0.18, 0.22)),
    "suv": dict(length=(4.2, 5.0), width=(1.80, 2.02), height=(1.60, 1.90),
                clear=(0.18, 0.27), wheel_r=(0.34, 0.42), belt=(0.54, 0.62),
                tail=(0.78, 0.92), a_base=(0.22, 0.31), roof_f=(0.33, 0.41),
                roof_r=(0.86, 0.94), c_base=(0.95, 0.99), over_f=(0.16, 0.20),
                over_r=(0.15, 0.19)),
    "van": dict(length=(4.6, 5.6), width=(1.86, 2.06), height=(1.85, 2.35),
                clear=(0.15, 0.22), wheel_r=(0.30, 0.36), belt=(0.40, 0.50),
                tail=(0.86, 0.95), a_base=(0.08, 0.16), roof_f=(0.18, 0.27),
                roof_r=(0.95, 0.985), c_base=(0.975, 0.995), over_f=(0.12, 0.16),
                over_r=(0.14, 0.18)),
    "pickup": dict(length=(4.9, 5.6), width=(1.82, 2.02), height=(1.70, 1.92),
                   clear=(0.20, 0.28), wheel_r=(0.36, 0.43), belt=(0.54, 0.62),
                   tail=(0.92, 0.98), a_base=(0.24, 0.32), roof_f=(0.34, 0.40),
                   roof_r=(0.50, 0.60), c_base=(0.56, 0.64), over_f=(0.15, 0.18),
                   over_r=(0.17, 0.22), bed_depth=(0.40, 0.52)),
    "truck": dict(length=(5.4, 6.6), width=(1.95, 2.25), height=(2.40, 2.95),
                  clear=(0.20, 0.30), wheel_r=(0.37, 0.46), belt=(0.34, 0.42),
                  tail=(0.90, 0.96), a_base=(0.06, 0.12), roof_f=(0.13, 0.19),
                  roof_r=(0.24, 0.30), c_base=(0.29, 0.33), over_f=(0.10, 0.14),
                  over_r=(0.17, 0.24), cab_h=(0.70, 0.84)),
}
# Types that may carry a roof box, and how often.
_ROOF_BOX_TYPES = ("sedan", "hatchback", "estate", "suv")
_ROOF_BOX_P = 0.25
_WHEEL_SEGMENTS = 28


@dataclass(frozen=True)
class CarShape:
    """One generated car: a watertight mesh in the canonical car frame, its type and its size."""

    mesh: object  # trimesh.Trimesh; typed loosely so importing this module stays light
    car_type: str
    size_m: tuple[float, float, float]  # length, width, height of the mesh's bounding box
    seed: int


def _draw(rng: np.random.Generator, car_type: str) -> dict[str, float]:
    # Always the same number of draws in the same order, so a seed gives the same car whatever
    # else changes; the roof box numbers are drawn even when there is none.
    ranges = {**_COMMON, **_RANGES[car_type]}
    p = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in sorted(ranges.items())}
    has_box = rng.random() < _ROOF_BOX_P
    box = rng.uniform([1.1, 0.55, 0.22, -0.1], [1.8, 0.85, 0.38, 0.1])
    p["roof_box"] = float(has_box and car_type in _ROOF_BOX_TYPES)
    p["box_len"], p["box_w"], p["box_h"], p["box_shift"] = (float(v) for v in box)
    return p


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


def _box(x0: float, x1: float, half_w: float, z0: float, z1: float):
    from manifold3d import Manifold

    return Manifold.cube([x1 - x0, 2.0 * half_w, z1 - z0]).translate([x0, -half_w, z0])


def _cylinder(height: float, radius: float, segments: int):
    """A centred z-cylinder. Positional arguments, because manifold3d 4 renamed the keyword
    ``circular_segments`` to ``quality``; the positions are the same in 3.x and 4.x."""
    from manifold3d import Manifold

    return Manifold.cylinder(height, radius, -1.0, segments, True)


def _y_cylinder(width: float, radius: float, x: float, y: float, z: float, segments: int):
    """A cylinder along y centred on (x, y, z): a tyre, an arch or an axle."""
    return _cylinder(width, radius, segments).rotate([90.0, 0.0, 0.0]).translate([x, y, z])


def _union(parts: list):
    from manifold3d import Manifold, OpType

    return Manifold.batch_boolean(parts, OpType.Add)


def _body_and_cabin(p: dict[str, float], car_type: str) -> list:
    L, W, H = p["length"], p["width"], p["height"]
    clear, belt_z = p["clear"], p["belt"] * H
    front, rear = L / 2.0, -L / 2.0
    nose_z = clear + p["nose"] * (belt_z - clear)
    tail_z = clear + p["tail"] * (belt_z - clear)
    x_at = lambda frac: front - frac * L  # noqa: E731  (fractions are measured from the front)
    hood_end = x_at(p["a_base"])
    # Lower body side profile, front to back: bumper, bonnet line, beltline, deck, rear bumper.
    body = np.array([
        [front - 0.10, clear], [front, clear + 0.12], [front, nose_z],
        [front - 0.25, nose_z + 0.06],
        [hood_end, belt_z], [x_at(p["c_base"]), belt_z], [rear + 0.08, tail_z],
        [rear, tail_z - 0.05], [rear, clear + 0.10], [rear + 0.12, clear],
    ])
    if car_type == "sedan":  # three-box: the boot deck sits a little below the beltline
        body[5, 1] = belt_z - 0.02
    if car_type in ("pickup", "truck"):  # the bed or the chassis runs level to the tail
        body[5:8, 1] = [belt_z, belt_z, belt_z - 0.03]
    roof_z = H * p.get("cab_h", 1.0)
    cabin = np.array([
        [hood_end, belt_z - 0.02], [x_at(p["roof_f"]), roof_z], [x_at(p["roof_r"]), roof_z],
        [x_at(p["c_base"]), belt_z - 0.02],
    ])
    cabin_hw = p["tumble"] * W / 2.0
    parts = [_profile_hull(body, W / 2.0, p["chamfer"]),
             _profile_hull(cabin, W / 2.0 * 0.97, W / 2.0 * 0.97 - cabin_hw)]
    if car_type == "truck":  # the cargo box, full width and height, behind a small gap
        box = np.array([[x_at(p["c_base"]) - 0.08, belt_z - 0.05], [x_at(p["c_base"]) - 0.08, H],
                        [rear, H], [rear, belt_z - 0.05]])
        parts.append(_profile_hull(box, W / 2.0, 0.03))
    if p["roof_box"]:
        mid = (x_at(p["roof_f"]) + x_at(p["roof_r"])) / 2.0 + p["box_shift"]
        half = min(p["box_len"], 0.9 * (x_at(p["roof_f"]) - x_at(p["roof_r"]))) / 2.0
        box = np.array([[mid + half, H - 0.03], [mid + half - 0.15, H + p["box_h"]],
                        [mid - half + 0.08, H + p["box_h"]], [mid - half, H - 0.03]])
        parts.append(_profile_hull(box, p["box_w"] / 2.0 * W / 1.8, 0.06))
    return parts


def _assemble(p: dict[str, float], car_type: str):
    L, W, H = p["length"], p["width"], p["height"]
    r = p["wheel_r"]
    tyre_w = 0.20 + 0.04 * (r - 0.29) / 0.1
    axles = (L / 2.0 - p["over_f"] * L, -L / 2.0 + p["over_r"] * L)
    wheel_y = W / 2.0 - tyre_w / 2.0 - 0.02
    body, *rest = _body_and_cabin(p, car_type)
    # Arches are cut only from the outer part of each side, so the body keeps its floor; an axle
    # joins each wheel pair through the body so the car is one connected solid.
    arch_w = tyre_w + 0.12
    arches = [_y_cylinder(arch_w, r + 0.05, x, s * (W / 2.0 - arch_w / 2.0 + 0.06), r,
                          _WHEEL_SEGMENTS) for x in axles for s in (-1.0, 1.0)]
    body = body - _union(arches)
    if car_type == "pickup":  # the open bed: a cavity behind the cab, walls 6 cm thick
        belt_z = p["belt"] * H
        x_cab = L / 2.0 - p["c_base"] * L
        floor = max(belt_z - p["bed_depth"], r + 0.15)  # above the axle; wheel wells may open
        body = body - _box(-L / 2.0 + 0.10, x_cab - 0.06, W / 2.0 - 0.08 - p["chamfer"],
                           floor, belt_z + 0.5)
    wheels = [_y_cylinder(tyre_w, r, x, s * wheel_y, r, _WHEEL_SEGMENTS)
              for x in axles for s in (-1.0, 1.0)]
    axle_pieces = [_y_cylinder(2.0 * wheel_y, 0.07, x, 0.0, r, 12) for x in axles]
    return _union([body, *rest, *wheels, *axle_pieces])


def _to_shape(solid, car_type: str, seed: int) -> CarShape:
    import trimesh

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


def type_for_seed(seed: int) -> str:
    """The type :func:`make_car` draws for ``seed`` when none is given."""
    rng = np.random.default_rng([int(seed), 0xCA7])
    return CAR_TYPES[int(rng.integers(len(CAR_TYPES)))]


def make_car(seed: int, car_type: str | None = None) -> CarShape:
    """A random watertight car under ``seed``; the type is drawn too unless given."""
    if car_type is not None and car_type not in CAR_TYPES:
        raise ValueError(f"car_type must be one of {', '.join(CAR_TYPES)}, not '{car_type}'")
    rng = np.random.default_rng([int(seed), 0xCA7])
    drawn = CAR_TYPES[int(rng.integers(len(CAR_TYPES)))]
    car_type = car_type or drawn
    return _to_shape(_assemble(_draw(rng, car_type), car_type), car_type, seed)


def make_primitive_car(seed: int) -> CarShape:
    """A car built from primitives: body box, cabin box and four cylinder wheels, random sizes.

    Unlike the family above there are no slopes, chamfers or arches; it stands in for car shapes
    a prior trained on :func:`make_car` never saw (type ``"primitive"``).
    """
    rng = np.random.default_rng([int(seed), 0xB0C5])
    L, W = rng.uniform(3.6, 5.4), rng.uniform(1.6, 2.05)
    clear, body_h = rng.uniform(0.12, 0.30), rng.uniform(0.50, 0.85)
    cab_l, cab_h = rng.uniform(0.40, 0.75) * L, rng.uniform(0.40, 0.80)
    cab_w = rng.uniform(0.80, 0.97) * W
    cab_x = rng.uniform(-0.15, 0.12) * L
    r, tyre_w = rng.uniform(0.28, 0.42), rng.uniform(0.18, 0.26)
    axle = L / 2.0 - rng.uniform(0.14, 0.22) * L - r
    r = max(r, clear + 0.06)  # the wheels must reach into the body to be one solid
    top = clear + body_h
    parts = [_box(-L / 2.0, L / 2.0, W / 2.0, clear, top),
             _box(cab_x - cab_l / 2.0, cab_x + cab_l / 2.0, cab_w / 2.0, top - 0.01, top + cab_h)]
    parts += [_y_cylinder(tyre_w, r, s_x * axle, s_y * (W / 2.0 - tyre_w / 2.0), r,
                          _WHEEL_SEGMENTS) for s_x in (-1.0, 1.0) for s_y in (-1.0, 1.0)]
    return _to_shape(_union(parts), "primitive", seed)
