"""Recipes for the city's objects, each a labelled mesh standing on the ground where it is put.

Raw labels: building 50, fence 51, vegetation 70, trunk 71, pole 80, traffic-sign 81, car 10.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from panomap.sim import geometry as g
from panomap.sim.geometry import LabelledMesh
from panomap.sim.parts import Layout, ParkedCar, Side
from panomap.sim.roads import WALK_OUTER, RoadNetwork

BUILDING, FENCE, VEGETATION, TRUNK, POLE, SIGN, CAR = 50, 51, 70, 71, 80, 81, 10


def _ground(net: RoadNetwork, p: np.ndarray) -> float:
    return float(net.surface_height(p[0], p[1]))


def building(net: RoadNetwork, rect: np.ndarray, height: float, n: np.ndarray,
             rng: np.random.Generator) -> list[LabelledMesh]:
    """A box or an L of two boxes filling ``rect``, sunk a little so no gap shows at its foot.

    ``n`` points from the street into the block: the full-width wing of an L faces the street.
    """
    x0, y0, x1, y1 = rect
    corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
    z0 = min(_ground(net, c) for c in corners) - 0.5
    top = max(_ground(net, c) for c in corners) + height
    if rng.random() < 0.6:
        parts = [(rect, top)]
    else:  # L shape: a wing along the street over the whole width, a back wing over part of it
        ax = 1 if abs(n[1]) > 0 else 0  # the axis pointing into the block
        other = 1 - ax
        lo, hi = np.array([x0, y0]), np.array([x1, y1])
        front = (hi[ax] - lo[ax]) * rng.uniform(0.4, 0.7)
        part = (hi[other] - lo[other]) * rng.uniform(0.35, 0.65)
        wing_a = np.r_[lo, hi].astype(float)
        if n[ax] > 0:  # the street is on the low side of the across axis
            wing_a[ax + 2] = lo[ax] + front
        else:
            wing_a[ax] = hi[ax] - front
        wing_b = np.r_[lo, hi].astype(float)
        if rng.random() < 0.5:
            wing_b[other + 2] = lo[other] + part
        else:
            wing_b[other] = hi[other] - part
        parts = [(wing_a, top), (wing_b, top + rng.uniform(-0.4, 0.4) * height)]
    out = []
    for r, z_top in parts:
        size = (r[2] - r[0], r[3] - r[1], max(z_top - z0, 2.5))
        out.append(g.box((0.5 * (r[0] + r[2]), 0.5 * (r[1] + r[3])), z0, size, BUILDING))
        if rng.random() < 0.3:  # a roof structure (stair house, plant room)
            s = (size[0] * rng.uniform(0.2, 0.4), size[1] * rng.uniform(0.2, 0.4), 2.5)
            c = (r[0] + s[0] / 2 + rng.uniform(0, size[0] - s[0]),
                 r[1] + s[1] / 2 + rng.uniform(0, size[1] - s[1]))
            out.append(g.box(c, z0 + size[2], s, BUILDING))
    out += _balconies(net, parts[0][0], z0 + 0.5, parts[0][1], n, rng)
    return out


def _balconies(net: RoadNetwork, r: np.ndarray, ground: float, top: float, n: np.ndarray,
               rng: np.random.Generator) -> list[LabelledMesh]:
    """Rows of balconies on the street facade of half the buildings with two or more floors,
    so that facades are not perfect planes."""
    floors = int((top - ground) // 3.0)
    if floors < 2 or rng.random() < 0.5:
        return []
    ax = 1 if abs(n[1]) > 0 else 0  # the axis from the street into the block
    other = 1 - ax
    face = r[ax] if n[ax] > 0 else r[ax + 2]
    offset = net.offset_y(face) if ax == 1 else net.offset_x(face)
    depth = min(1.2, abs(float(offset)) - WALK_OUTER - 0.3)  # stay off the sidewalk
    if depth < 0.5:
        return []
    width = r[other + 2] - r[other]
    count = max(1, int(width // 4.5))
    out = []
    for f in range(1, floors):
        for b in range(count):
            c = np.zeros(2)
            c[other] = r[other] + (b + 0.5) * width / count
            c[ax] = face - np.sign(n[ax]) * depth / 2
            size = [0.0, 0.0, 1.0]
            size[other], size[ax] = min(2.4, 0.8 * width / count), depth
            out.append(g.box((c[0], c[1]), ground + 3.0 * f - 0.1, tuple(size), BUILDING))
    return out


def front_boundary(lay: Layout, net: RoadNetwork, side: Side, s: float, length: float,
                   rng: np.random.Generator) -> None:
    """A fence or a hedge along the front of a lot, just inside the sidewalk."""
    if length < 0.8:
        return
    mid = side.at(s + length / 2, WALK_OUTER + 0.3)
    yaw = float(np.arctan2(side.t[1], side.t[0]))
    z0 = _ground(net, mid) - 0.1
    if rng.random() < 0.6:
        mesh = g.box(mid, z0, (length, 0.05, rng.uniform(1.0, 1.9)), FENCE, yaw)
    else:
        mesh = g.box(mid, z0, (length, rng.uniform(0.6, 1.0), rng.uniform(0.8, 1.6)),
                     VEGETATION, yaw)
    lay.add(mid, mesh)


def tree(net: RoadNetwork, p: np.ndarray, rng: np.random.Generator) -> LabelledMesh:
    z0 = _ground(net, p) - 0.1
    r, h = rng.uniform(0.12, 0.25), rng.uniform(1.8, 3.2)
    rxy, rz = rng.uniform(1.5, 3.0), rng.uniform(1.2, 2.5)
    trunk = g.cylinder((p[0], p[1], z0), r, h + 0.5 * rz, TRUNK, segments=8)
    crown = g.blob((p[0], p[1], z0 + h + 0.6 * rz), (rxy, rxy * rng.uniform(0.8, 1.2), rz),
                   VEGETATION, rng, roughness=0.18)
    return LabelledMesh.concat([trunk, crown])


def bush(net: RoadNetwork, p: np.ndarray, r: float, rng: np.random.Generator) -> LabelledMesh:
    z0 = _ground(net, p)
    return g.blob((p[0], p[1], z0 + 0.4 * r), (r, r * rng.uniform(0.7, 1.3), 0.7 * r),
                  VEGETATION, rng, roughness=0.25, subdivisions=1)


def lamp(net: RoadNetwork, p: np.ndarray, facing: np.ndarray, rng: np.random.Generator
         ) -> LabelledMesh:
    """A street lamp: a pole with an arm reaching over the road."""
    z0 = _ground(net, p) - 0.1
    h = rng.uniform(6.0, 8.0)
    yaw = float(np.arctan2(facing[1], facing[0]))
    arm_c = p + 0.75 * facing
    return LabelledMesh.concat([
        g.cylinder((p[0], p[1], z0), 0.09, h, POLE),
        g.box(arm_c, z0 + h - 0.15, (1.5, 0.1, 0.1), POLE, yaw),
        g.box(p + 1.4 * facing, z0 + h - 0.35, (0.5, 0.25, 0.2), POLE, yaw),
    ])


def sign(net: RoadNetwork, p: np.ndarray, facing: np.ndarray, rng: np.random.Generator
         ) -> LabelledMesh:
    """A traffic sign: a thin pole with a plate facing the traffic."""
    z0 = _ground(net, p) - 0.1
    yaw = float(np.arctan2(facing[1], facing[0]))
    side = rng.uniform(0.55, 0.8)
    return LabelledMesh.concat([
        g.cylinder((p[0], p[1], z0), 0.04, 2.6, POLE, segments=6),
        g.box(p + 0.05 * facing, z0 + 2.1, (0.04, side, side), SIGN, yaw),
    ])


@cache
def car_shape(seed: int):
    """Helper D's car generator, cached: the city pool reuses shapes."""
    from panomap.sim.cars import make_car

    return make_car(seed)


def parked_car(net: RoadNetwork, car, p: np.ndarray, yaw: float, instance_id: int
               ) -> ParkedCar:
    z = float(net.road_height(p[0], p[1]))
    mesh = g.place(car.mesh.vertices, car.mesh.faces, (p[0], p[1]), z, yaw, CAR, instance_id)
    size = tuple(float(v) for v in car.size_m)
    return ParkedCar(instance_id, int(car.seed), car.car_type,
                     (float(p[0]), float(p[1]), z + size[2] / 2), size, float(yaw), mesh)
