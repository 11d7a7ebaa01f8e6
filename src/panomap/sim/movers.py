"""Moving cars (raw 252) and walking pedestrians (raw 254), placed anew for every scan.

Some cars are spawned where the ego sees them: one follows the ego's route ahead of it, others
come towards it in the opposite lane; the rest wander the grid. Pedestrians walk to and fro on
sidewalks near the ego route, swinging their legs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.sim import geometry as g
from panomap.sim.geometry import LabelledMesh
from panomap.sim.parts import Layout
from panomap.sim.roads import LANE_W
from panomap.sim.trajectory import Grid, Route, lane_route, walk

MOVING_CAR, MOVING_PERSON = 252, 254
CAR_ID_BASE, PERSON_ID_BASE = 1000, 2000
MOVER_SEED_OFFSET = 500_000  # moving-car shapes: held out from the prior, apart from parked ones


@dataclass
class MovingCar:
    instance_id: int
    route: Route
    s_of_scan: np.ndarray  # (num_scans,) arc length per scan; outside [0, length] = not there
    vertices: np.ndarray
    faces: np.ndarray

    def mesh(self, net, k: int) -> LabelledMesh | None:
        s = self.s_of_scan[k]
        if not 0.0 <= s <= self.route.length:
            return None
        xy, yaw = self.route.at(np.array([s]))
        z = float(net.road_height(xy[0, 0], xy[0, 1]))
        return g.place(self.vertices, self.faces, xy[0], z, float(yaw[0]), MOVING_CAR,
                       self.instance_id)


@dataclass
class Pedestrian:
    instance_id: int
    a: np.ndarray
    b: np.ndarray
    s0: float
    speed: float  # metres per scan
    height: float

    def position(self, k: int) -> tuple[np.ndarray, float, float]:
        seg = self.b - self.a
        length = float(np.linalg.norm(seg))
        u = (self.s0 + self.speed * k) % (2 * length)
        forward = u < length
        pos = self.a + seg * ((u if forward else 2 * length - u) / length)
        yaw = float(np.arctan2(seg[1], seg[0]) + (0.0 if forward else np.pi))
        return pos, yaw, u

    def mesh(self, net, k: int) -> LabelledMesh:
        pos, yaw, u = self.position(k)
        z0 = float(net.surface_height(pos[0], pos[1]))
        swing = 0.45 * np.sin(u / 0.35)
        return _person(pos, z0, yaw, self.height, swing=swing, iid=self.instance_id)


def _person(pos: np.ndarray, z0: float, yaw: float, h: float, swing: float, iid: int
            ) -> LabelledMesh:
    leg = 0.47 * h
    parts = []
    for side, sign in ((-0.1, 1.0), (0.1, -1.0)):
        v = g.UNIT_BOX_V * np.array([0.14, 0.14, leg]) - np.array([0.0, 0.0, leg])
        c, s = np.cos(sign * swing), np.sin(sign * swing)
        v = v @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]).T + np.array([0.0, side, leg])
        parts.append(g.labelled(v, g.UNIT_BOX_F, MOVING_PERSON, iid))
    parts.append(g.box((0.0, 0.0), leg, (0.25, 0.42, 0.33 * h), MOVING_PERSON, instance=iid))
    parts.append(g.box((0.0, 0.0), leg + 0.34 * h, (0.2, 0.18, 0.14 * h), MOVING_PERSON,
                       instance=iid))
    body = LabelledMesh.concat(parts)
    body.vertices = body.vertices @ g.rot_z(yaw).T + np.array([pos[0], pos[1], z0])
    return body


def _other_lane(route: Route) -> Route:
    """The ego route driven the other way, in the opposite lane."""
    xy, yaw = route.at(route.s)
    left = np.stack([-np.sin(yaw), np.cos(yaw)], 1)
    pts = (xy + LANE_W * left)[::-1]
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    return Route(pts, s)


def spawn_cars(lay: Layout, ego: Route, ego_s: np.ndarray, count: int,
               rng: np.random.Generator) -> list[MovingCar]:
    from panomap.sim.cars import HELDOUT_SEED_BASE
    from panomap.sim.furniture import car_shape

    n = len(ego_s)
    k = np.arange(n)
    oncoming = _other_lane(ego)
    grid = Grid(lay.net)
    cars = []
    for c in range(count):
        shape = car_shape(HELDOUT_SEED_BASE + MOVER_SEED_OFFSET + c)
        if c == 0:  # follows the ego 8-19 m ahead
            gap = rng.uniform(11.0, 16.0) + 3.0 * np.sin(2 * np.pi * k / rng.uniform(30, 60))
            route, s = ego, ego_s + gap
        elif c % 2 == 1:  # comes towards the ego and passes it mid-sequence
            meet = int(rng.integers(n // 4, max(n // 4 + 1, 3 * n // 4)))
            v = rng.uniform(0.7, 1.2)
            route = oncoming
            s = (oncoming.length - ego_s[meet]) + v * (k - meet)
        else:  # wanders the grid from a crossing near the ego route
            p = ego.at(np.array([rng.uniform(0, ego_s[-1])]))[0][0]
            node = (int(np.abs(grid.xs - p[0]).argmin()), int(np.abs(grid.ys - p[1]).argmin()))
            moves = grid.moves(node)
            if not moves:
                continue
            nodes = walk(grid, node, int(rng.choice(moves)), 1.5 * n + 60.0, rng)
            if len(nodes) < 2:
                continue
            route = lane_route(np.array([grid.xy(q) for q in nodes]))
            s = rng.uniform(0.0, 20.0) + rng.uniform(0.6, 1.1) * k
        cars.append(MovingCar(CAR_ID_BASE + c, route, s, np.asarray(shape.mesh.vertices),
                              np.asarray(shape.mesh.faces, np.int32)))
    return cars


def spawn_pedestrians(lay: Layout, ego_xy: np.ndarray, count: int, rng: np.random.Generator
                      ) -> list[Pedestrian]:
    walks = [w for w in lay.walks if _near(w, ego_xy, 30.0)] or lay.walks
    out = []
    for p in range(count):
        a, b = walks[int(rng.integers(len(walks)))]
        length = float(np.linalg.norm(b - a))
        out.append(Pedestrian(PERSON_ID_BASE + p, a, b, rng.uniform(0, 2 * length),
                              rng.uniform(0.11, 0.16), rng.uniform(1.55, 1.9)))
    return out


def _near(w: tuple[np.ndarray, np.ndarray], pts: np.ndarray, radius: float) -> bool:
    a, b = w
    u = np.linspace(0, 1, 12)[:, None]
    seg = a + u * (b - a)
    d = np.linalg.norm(seg[:, None, :] - pts[None, ::5, :], axis=-1)
    return bool(d.min() < radius)


def movers_meshes(net, cars: list[MovingCar], people: list[Pedestrian], k: int,
                  sensor_xy: np.ndarray, radius: float = 90.0) -> list[LabelledMesh]:
    """Each mover of scan ``k`` within ``radius`` of the sensor, away from the ego car itself."""
    parts = []
    for mover in [*cars, *people]:
        m = mover.mesh(net, k)
        if m is None:
            continue
        d = np.linalg.norm(m.vertices[:, :2].mean(0) - sensor_xy)
        if 3.5 < d < radius:
            parts.append(m)
    return parts
