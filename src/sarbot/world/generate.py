"""Random buildings for whole missions: the stack on floors it has never seen, not only the three built-ins.

Two layouts, drawn from one ``numpy.random.Generator``:

- ``offices``: a corridor (1.6-2.4 m wide) along the building's length with rooms off both sides (3-5.5 m wide),
  each behind a doorway of 1.0-1.3 m in the corridor wall, or open to it;
- ``hall``: one open floor with racks (long boxes) and pillars, aisles at least 1.4 m wide;
- ``rubble``: nothing at right angles inside: diagonal wall pieces at 15-75 degrees to the outer walls, a round
  room (a 16-sided ring of short walls with one doorway) and rubble (boxes at any yaw).

Clutter, fires (most with a smoke column) and victims are placed by rejection sampling on the ground-truth
raster: an item's covering circle keeps a set clearance (0.8-1.4 m; a building's first fire and victim may get
less rather than none) from every solid cell (the Euclidean distance transform of the free space, scipy), so that
the robot can get round it, its LiDAR sees the floor behind it, and its camera sees each hazard from more than one
side. The start (the corridor's west end, or the hall's west side) is kept free. :func:`reachability` checks the
result on the ground truth: the free space the robot's centre can reach with a margin, no free space farther than
0.6 m from it (no sealed room, no gap too narrow to enter), every hazard within 0.5 m of it (all hold by
construction, and are tested over many seeds).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from sarbot.world.geometry import ROBOT_CLEARANCE_RADIUS_M, rasterize
from sarbot.world.scenario import BoxObstacle, CylinderObstacle, Fire, RobotSpec, Scenario, Smoke, Victim, Wall

LAYOUTS: tuple[str, ...] = ("offices", "hall", "rubble")
RESOLUTION_M = 0.05
WALL_T_M = 0.1  # interior walls
OUTER_T_M = 0.2  # the scenario's outer walls (``wall_thickness``)


@dataclass(frozen=True, slots=True)
class Reachability:
    reachable_m2: float  # free area the robot's centre can reach (clearance ROBOT_CLEARANCE_RADIUS_M + 5 cm)
    unreachable_free_m2: float  # free area farther than 0.6 m from every reachable centre (sealed, too narrow)
    hazard_distance_m: list[float]  # per fire and victim: distance from its surface to the nearest reachable cell


MIN_SIDE_M, MAX_GENERATED_SIDE_M = 8.0, 120.0


def random_building(
    rng: np.random.Generator, name: str = "random", layout: str | None = None, size: tuple[float, float] | None = None
) -> Scenario:
    """A random building (``layout``: one of :data:`LAYOUTS`, drawn when None: offices 70 %, hall 30 %) of a
    drawn size (10-18 x 8-13 m) or of ``size`` (m): a larger building gets proportionally more racks, rubble,
    clutter and hazards, and offices taller than 14 m get several corridors off a spine along the west wall."""
    kind = layout or ("offices" if rng.random() < 0.7 else "hall")
    if kind not in LAYOUTS:
        raise ValueError(f"layout: '{kind}' is not one of {', '.join(LAYOUTS)}")
    w = round(float(rng.uniform(10.0, 18.0)) * 2) / 2
    h = round(float(rng.uniform(8.0, 13.0)) * 2) / 2
    if size is not None:
        if not all(MIN_SIDE_M <= v <= MAX_GENERATED_SIDE_M for v in size):
            raise ValueError(f"size: sides must lie in {MIN_SIDE_M:g}-{MAX_GENERATED_SIDE_M:g} m, not {size}")
        w, h = float(size[0]), float(size[1])
    more = max(1.0, w * h / 150.0)  # how many default-sized buildings this one holds
    hx, hy = w / 2 - OUTER_T_M / 2, h / 2 - OUTER_T_M / 2  # inner faces of the outer walls
    walls: list[Wall] = []
    if kind == "offices" and h > 14.0:
        cw = float(rng.uniform(1.6, 2.4))
        walls = _office_wings(rng, hx, hy, cw)
        start = (-hx + 1.0, 0.0, math.pi / 2)
    elif kind == "offices":
        cw = float(rng.uniform(1.6, 2.4))
        walls = _office_walls(rng, hx, hy, cw)
        start = (-hx + 1.0, 0.0, 0.0)
    else:
        start = (-hx + 1.0, float(rng.uniform(-hy / 2, hy / 2)), 0.0)
    if kind == "rubble":
        walls = _rubble_walls(rng, hx, hy, start)
    scn = Scenario(name=name, size=(w, h), wall_thickness=OUTER_T_M, walls=walls, robot=RobotSpec(start=start))
    place = _Placer(scn, rng)
    obstacles: list[BoxObstacle | CylinderObstacle] = []
    if kind == "rubble":
        for _ in range(round(int(rng.integers(5, 11)) * more)):  # rubble: slabs and blocks at any angle
            sx, sy = float(rng.uniform(0.3, 1.4)), float(rng.uniform(0.2, 0.7))
            c = place.spot(math.hypot(sx, sy) / 2, 1.0)
            if c is not None:
                yaw = float(rng.uniform(0.0, math.pi))
                obstacles.append(
                    BoxObstacle(shape="box", center=c, size=(sx, sy), height=float(rng.uniform(0.3, 0.9)), yaw=yaw)
                )
                place.add(obstacles=obstacles)
    if kind == "hall":
        for _ in range(round(int(rng.integers(3, 9)) * more)):  # racks: long boxes along either axis, aisles >= 1.4 m
            length, depth = float(rng.uniform(1.5, 4.0)), float(rng.uniform(0.5, 1.0))
            yaw = 0.0 if rng.random() < 0.5 else math.pi / 2
            c = place.spot(math.hypot(length, depth) / 2, 1.4)
            if c is not None:
                obstacles.append(BoxObstacle(shape="box", center=c, size=(length, depth), height=1.2, yaw=yaw))
                place.add(obstacles=obstacles)
    for _ in range(round(int(rng.integers(2, 7)) * more)):  # clutter: furniture, crates, pillars
        if rng.random() < 0.65:
            sx, sy = float(rng.uniform(0.4, 1.2)), float(rng.uniform(0.3, 0.8))
            c = place.spot(math.hypot(sx, sy) / 2, 0.8)
            if c is not None:
                yaw = float(rng.choice([0.0, math.pi / 2, float(rng.uniform(0.0, math.pi))]))
                h_m = float(rng.uniform(0.4, 1.1))
                obstacles.append(BoxObstacle(shape="box", center=c, size=(sx, sy), height=h_m, yaw=yaw))
        else:
            r = float(rng.uniform(0.12, 0.35))
            c = place.spot(r, 0.8)
            if c is not None:
                obstacles.append(CylinderObstacle(shape="cylinder", center=c, radius=r, height=1.0))
        if c is not None:  # (re-rasterise only when something was placed)
            place.add(obstacles=obstacles)
    fires: list[Fire] = []
    smoke: list[Smoke] = []
    hazards = math.ceil(more / 4)  # a few more fires and victims per four default buildings' floor
    for n in range(int(rng.integers(1, 3)) * hazards):
        s = float(rng.uniform(0.4, 0.8))
        r = s / math.sqrt(2)
        c = place.spot_at_least(r, (1.2, 1.0, 0.8, 0.6)) if n == 0 else place.spot(r, 1.2)
        if c is None:
            continue
        room = place.clearance_at(c)  # from the fire's centre to the nearest solid cell
        fires.append(Fire(center=c, size=(s, s), height=float(rng.uniform(0.6, 1.0))))
        if rng.random() < 0.6 and room - 0.05 >= 0.6:  # a smoke column that stays inside the room
            radius = min(float(rng.uniform(0.7, 1.3)), room - 0.05)
            smoke.append(Smoke(center=c, radius=radius, height=1.8, density=float(rng.uniform(0.25, 0.5))))
        place.add(fires=fires)
    victims: list[Victim] = []
    for n in range(int(rng.integers(1, 4)) * hazards):
        c = place.spot_at_least(0.3, (1.0, 0.8, 0.6)) if n == 0 else place.spot(0.3, 1.0)
        if c is not None:
            victims.append(Victim(center=c))
            place.add(victims=victims)
    return place.scenario.model_copy(update={"smoke": smoke})


def _rubble_walls(rng: np.random.Generator, hx: float, hy: float, start: tuple[float, float, float]) -> list[Wall]:
    """Diagonal wall pieces and a round room with one doorway, kept 1.2 m from the outer walls (and 1.0-1.5 m from each
    other and the start), so that the robot gets round every piece."""
    walls: list[Wall] = []
    keep: list[tuple[float, float, float]] = [(start[0], start[1], 1.5)]  # discs that later pieces stay out of
    radius = float(rng.uniform(1.5, 2.1))
    if hx > radius + 2.5 and hy > radius + 1.8:  # the round room, away from the start
        cx = (
            float(rng.uniform(-hx + radius + 3.5, hx - radius - 1.6)) if hx - radius - 1.6 > -hx + radius + 3.5 else 0.0
        )
        cy = float(rng.uniform(-hy + radius + 1.6, hy - radius - 1.6))
        sides, door = 16, int(rng.integers(0, 16))
        corners = [
            (
                cx + radius * math.cos(2 * math.pi * i / sides),
                cy + radius * math.sin(2 * math.pi * i / sides),
            )
            for i in range(sides + 1)
        ]
        for i in range(sides):
            if i not in (door, (door + 1) % sides):  # a doorway two sides wide (about 1.2-1.6 m)
                walls.append(Wall(start=corners[i], end=corners[i + 1], thickness=WALL_T_M))
        keep.append((cx, cy, radius + 1.0))
    for _ in range(int(rng.integers(2, 5))):
        length = float(rng.uniform(2.0, 4.5))
        angle = float(rng.uniform(math.radians(15), math.radians(75))) + float(rng.integers(0, 2)) * math.pi / 2
        half = length / 2
        for _try in range(30):
            cx, cy = float(rng.uniform(-hx + 1.2 + half, hx - 1.2 - half)), float(rng.uniform(-hy + 1.2, hy - 1.2))
            ends = [(cx + t * half * math.cos(angle), cy + t * half * math.sin(angle)) for t in (-1.0, 0.0, 1.0)]
            inside = all(abs(x) <= hx - 1.2 and abs(y) <= hy - 1.2 for x, y in ends)
            if inside and all(math.hypot(x - kx, y - ky) >= kr for x, y in ends for kx, ky, kr in keep):
                walls.append(Wall(start=ends[0], end=ends[2], thickness=WALL_T_M))
                keep.extend((x, y, 1.3) for x, y in ends)
                break
    return walls


def _office_wings(rng: np.random.Generator, hx: float, hy: float, cw: float) -> list[Wall]:
    """A tall office floor: a spine corridor along the west wall and east-west wings, each a corridor with rooms
    on both sides (as :func:`_office_walls`), the wings back to back; each wing's corridor opens on the spine."""
    walls: list[Wall] = []
    spine_x = -hx + cw + 0.4  # the spine's east wall
    n = max(2, round(2 * hy / 11.0))
    bounds = np.linspace(-hy, hy, n + 1)
    openings = []
    for lo, hi in itertools.pairwise(bounds):
        yc = float((lo + hi) / 2)
        half = float((hi - lo) / 2)
        wing = _office_walls(rng, (hx - spine_x) / 2, half, cw)
        dx = (hx + spine_x) / 2  # the wing's local frame: centred between the spine and the east wall
        for wl in wing:
            walls.append(
                Wall(
                    start=(wl.start[0] + dx, wl.start[1] + yc),
                    end=(wl.end[0] + dx, wl.end[1] + yc),
                    thickness=wl.thickness,
                )
            )
        openings.append((yc - cw / 2, yc + cw / 2))
        if hi < hy:  # the wall between this wing's north rooms and the next wing's south rooms
            walls.append(Wall(start=(spine_x, float(hi)), end=(hx + OUTER_T_M / 2, float(hi)), thickness=WALL_T_M))
    y = -hy - OUTER_T_M / 2
    for lo, hi in openings:  # the spine's east wall, open where each corridor meets it
        walls.append(Wall(start=(spine_x, y), end=(spine_x, lo), thickness=WALL_T_M))
        y = hi
    walls.append(Wall(start=(spine_x, y), end=(spine_x, hy + OUTER_T_M / 2), thickness=WALL_T_M))
    return walls


def _office_walls(rng: np.random.Generator, hx: float, hy: float, cw: float) -> list[Wall]:
    """Corridor walls at y = +-cw/2 with a doorway per room (or none: the room is open), room dividers."""
    walls: list[Wall] = []
    for side in (1.0, -1.0):
        y = side * cw / 2
        xs = [-hx]
        while xs[-1] < hx - 3.0:  # room boundaries 3-5.5 m apart; the last room takes what is left (>= 3 m)
            nxt = xs[-1] + float(rng.uniform(3.0, 5.5))
            xs.append(nxt if nxt < hx - 3.0 else hx)
        if xs[-1] < hx:
            xs[-1] = hx
        for x in xs[1:-1]:  # dividers from the corridor wall to the outer wall
            walls.append(Wall(start=(x, y), end=(x, side * (hy + OUTER_T_M / 2)), thickness=WALL_T_M))
        cuts: list[tuple[float, float]] = []  # openings in this corridor wall
        for a, b in itertools.pairwise(xs):
            if rng.random() < 0.15:
                cuts.append((a + 0.3, b - 0.3))  # open to the corridor
                continue
            door = float(rng.uniform(1.0, 1.3))
            lo = float(rng.uniform(a + 0.4, b - 0.4 - door))
            cuts.append((lo, lo + door))
        x = -hx - OUTER_T_M / 2
        for lo, hi in cuts:
            walls.append(Wall(start=(x, y), end=(lo, y), thickness=WALL_T_M))
            x = hi
        walls.append(Wall(start=(x, y), end=(hx + OUTER_T_M / 2, y), thickness=WALL_T_M))
    return walls


class _Placer:
    """Rejection sampling of covering circles on the clearance field of the scenario built so far."""

    def __init__(self, scenario: Scenario, rng: np.random.Generator, tries: int = 60) -> None:
        self.scenario, self.rng, self.tries = scenario, rng, tries
        self._refresh()

    def _refresh(self) -> None:
        grid = rasterize(self.scenario, RESOLUTION_M, margin_m=0.0)
        free = grid.data == 0
        sx, sy, _ = self.scenario.robot.start
        i, j = grid.world_to_cell(sx, sy)
        free[j, i] = False  # the start counts as an obstacle, so that nothing is placed on the robot
        self._grid = grid
        self._dist = ndimage.distance_transform_edt(free) * RESOLUTION_M

    def clearance_at(self, xy: tuple[float, float]) -> float:
        i, j = self._grid.world_to_cell(*xy)
        return float(self._dist[j, i])

    def spot(self, radius_m: float, clearance_m: float) -> tuple[float, float] | None:
        """A centre whose circle of ``radius_m`` keeps ``clearance_m`` from every solid cell and the start."""
        hx, hy = self.scenario.inner_half_extent
        for _ in range(self.tries):
            c = (float(self.rng.uniform(-hx, hx)), float(self.rng.uniform(-hy, hy)))
            if self.clearance_at(c) >= radius_m + clearance_m + RESOLUTION_M:
                return (round(c[0], 2), round(c[1], 2))
        return None

    def spot_at_least(self, radius_m: float, clearances_m: tuple[float, ...]) -> tuple[float, float] | None:
        """:meth:`spot` with the first clearance that finds one (the building's first fire and victim are
        placed with less room rather than not at all). Where the random tries miss at the last clearance, the
        cell of greatest clearance, when it has enough: a small building's only such room may be a few cells."""
        for clearance in clearances_m:
            c = self.spot(radius_m, clearance)
            if c is not None:
                return c
        j, i = np.unravel_index(int(np.argmax(self._dist)), self._dist.shape)
        if self._dist[j, i] >= radius_m + clearances_m[-1] + 2 * RESOLUTION_M:
            x, y = self._grid.cell_to_world(i, j)
            return (round(float(x), 2), round(float(y), 2))
        return None

    def add(self, **lists: object) -> None:
        self.scenario = self.scenario.model_copy(update=dict(lists))
        self._refresh()


def reachability(scenario: Scenario, near_m: float = 0.6) -> Reachability:
    """What the robot can reach and see in ``scenario`` (ground truth; for checks, not for the stack)."""
    grid = rasterize(scenario, RESOLUTION_M, margin_m=0.0)
    free = grid.data == 0
    clear = ndimage.distance_transform_edt(free) * RESOLUTION_M > ROBOT_CLEARANCE_RADIUS_M + 0.05
    labels, _ = ndimage.label(clear)
    sx, sy, _ = scenario.robot.start
    i, j = grid.world_to_cell(sx, sy)
    reach = labels == labels[j, i] if labels[j, i] else np.zeros_like(clear)
    to_reach = _distance_to(reach)
    area = RESOLUTION_M**2
    dists = []
    ii, jj = np.meshgrid(np.arange(grid.width), np.arange(grid.height))
    x, y = grid.cell_to_world(ii, jj)
    circles = [(f.center, math.hypot(*f.size) / 2) for f in scenario.fires]
    circles += [(v.center, v.radius) for v in scenario.victims]
    for (cx, cy), r in circles:  # each hazard's covering circle
        ring = np.abs(np.hypot(x - cx, y - cy) - r) < RESOLUTION_M
        dists.append(float(to_reach[ring].min()) if ring.any() else math.inf)
    return Reachability(
        reachable_m2=float(reach.sum() * area),
        unreachable_free_m2=float((free & (to_reach > near_m)).sum() * area),
        hazard_distance_m=dists,
    )


def _distance_to(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float64]:
    if not mask.any():
        return np.full(mask.shape, math.inf)
    return np.asarray(ndimage.distance_transform_edt(~mask), dtype=np.float64) * RESOLUTION_M
