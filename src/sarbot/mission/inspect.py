"""Looking again, after exploration: at hazards seen only in part, and at objects the camera never saw.

The LiDAR maps a room long before the forward camera has looked at everything in it, and a victim is only found
when the camera sees it. :class:`CameraCoverage` records which occupied map cells have been in the camera's view
(rays over the map within the field of view and 4 m, stopped at the first occupied cell). After exploration the
inspector visits (1) every hazard seen only in part (the object cut by the image edge: a biased position) and
every fire seen whole only from afar, and (2) the object surfaces the camera never saw (unseen occupied cells of
small connected components, not the building's walls), all of them nearest first (a greedy tour; hazards are
visited however many visits the sweep of surfaces has used). For each target it picks a viewpoint
1.5-1.8 m away (2.5 m for a fire) with a clear approach (free, low-cost, reachable cells), drives there with the
navigator, turns to face the target and holds still for the camera. Each target is visited once, and the
number of surface visits is bounded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sarbot.core.grid import FREE, OCCUPIED, OccupancyGrid
from sarbot.core.messages import Twist
from sarbot.core.transforms import Pose2D, wrap_angle
from sarbot.nav.costmap import Costmap
from sarbot.nav.navigator import GoalStatus, Navigator
from sarbot.nav.planner import reachable_from, traversal_cost
from sarbot.perception.fusion import Track


def seen_well(track: Track, fire_near_m: float = 3.0) -> bool:
    """Seen whole at least once (a fire: whole from within ``fire_near_m``, where its box is placed best); a track
    that is not has only biased views so far (cut by the image edge, or from afar)."""
    return bool(track.near_whole(fire_near_m) if track.kind == "fire" else any(track.whole))


class CameraCoverage:
    """World cells (i, j at the map resolution) of occupied map cells that have been in the camera's view."""

    def __init__(self, hfov_rad: float, range_m: float = 4.0, rays: int = 40) -> None:
        self.hfov_rad, self.range_m, self.rays = hfov_rad, range_m, rays
        self.seen: set[tuple[int, int]] = set()

    def mark(self, camera: Pose2D, grid: OccupancyGrid) -> None:
        self.seen |= self.visible(camera, grid)

    def visible(self, camera: Pose2D, grid: OccupancyGrid) -> set[tuple[int, int]]:
        """The occupied cells (world cell indices) the camera at ``camera`` would see first along its rays."""
        res = grid.resolution_m
        a = camera.theta + np.linspace(-self.hfov_rad / 2, self.hfov_rad / 2, self.rays)
        t = np.arange(1, int(self.range_m / (res * 0.5))) * res * 0.5
        x = camera.x + np.outer(np.cos(a), t)
        y = camera.y + np.outer(np.sin(a), t)
        i, j = grid.world_to_cell(x, y)
        inside = grid.in_bounds(i, j)
        v = np.full(i.shape, -1, dtype=np.int16)
        v[inside] = grid.data[j[inside], i[inside]]
        hit = v == OCCUPIED
        first = np.argmax(hit, axis=1)
        oi = round(grid.origin_x_m / res)
        oj = round(grid.origin_y_m / res)
        rows = np.flatnonzero(hit.any(axis=1))
        ks = first[rows]
        return {(int(a) + oi, int(b) + oj) for a, b in zip(i[rows, ks], j[rows, ks], strict=True)}

    def unseen_clusters(
        self,
        grid: OccupancyGrid,
        min_cells: int = 6,
        max_object_cells: int | None = 400,
        near: tuple[float, float] | None = None,
    ) -> list[tuple[float, float, int]]:
        """Centroids (world) and sizes of 8-connected clusters of occupied cells never seen, largest first (or
        nearest to ``near`` first). Only cells on an object's surface (next to free space) count: the inside of
        walls can never be seen. With ``max_object_cells``, only the surfaces of objects count: connected
        occupied components of at most that many cells (boxes, crates, people, fires), not the building's walls,
        which hold nothing to find."""
        return [(x, y, len(c)) for x, y, c in self.unseen_cluster_cells(grid, min_cells, max_object_cells, near)]

    def unseen_cluster_cells(
        self,
        grid: OccupancyGrid,
        min_cells: int = 6,
        max_object_cells: int | None = 400,
        near: tuple[float, float] | None = None,
    ) -> list[tuple[float, float, set[tuple[int, int]]]]:
        """As :meth:`unseen_clusters`, with each cluster's cells (world cell indices, as in :attr:`seen`)."""
        from scipy import ndimage

        eight = np.ones((3, 3), dtype=bool)
        occ = grid.data == OCCUPIED
        surface = occ & ndimage.binary_dilation(grid.data == FREE, structure=eight)
        if max_object_cells is not None:
            comp, _ = ndimage.label(occ, structure=eight)
            sizes = np.bincount(comp.ravel())
            surface &= sizes[comp] <= max_object_cells
        res = grid.resolution_m
        oi, oj = round(grid.origin_x_m / res), round(grid.origin_y_m / res)
        jj, ii = np.nonzero(surface)
        unseen = np.array(
            [(int(ci) + oi, int(cj) + oj) not in self.seen for ci, cj in zip(ii, jj, strict=True)], dtype=np.bool_
        )
        mask = np.zeros_like(surface)
        mask[jj[unseen], ii[unseen]] = True
        labels, n = ndimage.label(mask, structure=eight)
        out = []
        for k in range(1, n + 1):
            cj, ci = np.nonzero(labels == k)
            if len(ci) >= min_cells:
                x, y = grid.cell_to_world(ci.mean(), cj.mean())
                cells = {(int(a) + oi, int(b) + oj) for a, b in zip(ci, cj, strict=True)}
                out.append((float(x), float(y), cells))
        if near is not None:
            out.sort(key=lambda c: math.hypot(c[0] - near[0], c[1] - near[1]))
        else:
            out.sort(key=lambda c: -len(c[2]))
        return out


def line_of_sight(grid: OccupancyGrid, a: tuple[float, float], b: tuple[float, float], near_b_m: float) -> bool:
    """No occupied map cell on the segment from ``a`` to ``b`` but within ``near_b_m`` of ``b`` (the target
    object's own surface). Sampled at half the map's resolution."""
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    t = np.arange(0.0, max(length - near_b_m, 0.0), 0.5 * grid.resolution_m)
    if not len(t):
        return True
    x = a[0] + (b[0] - a[0]) * t / length
    y = a[1] + (b[1] - a[1]) * t / length
    i, j = grid.world_to_cell(x, y)
    ok = grid.in_bounds(i, j)
    return not bool(np.any(grid.data[j[ok], i[ok]] == OCCUPIED))


@dataclass
class Inspector:
    view_distance_m: float = 1.8
    fire_view_distance_m: float = 2.5  # a fire (up to 0.8 m wide) fits the view with margin; its box is best at 2-3 m
    fire_near_view_m: float = 3.0  # a fire seen whole only from farther than this is looked at again
    face_tolerance_rad: float = math.radians(3.0)
    face_timeout_s: float = 6.0
    hold_s: float = 1.5
    done_tracks: set[int] = field(default_factory=set)
    done_spots: list[tuple[float, float]] = field(default_factory=list)
    max_visits: int = 12
    max_viewpoint_cost: int = 128
    spot_radius_m: float = 0.4  # an unseen surface this close to one already visited is not visited again
    object_radius_m: float = 0.6  # occupied cells this close to a target are its own surface, not in the way
    coverage: CameraCoverage | None = None
    finished: bool = False
    _target: tuple[float, float] | None = None
    _phase: str = "idle"  # idle -> go -> face -> hold
    _until: float = 0.0
    inspected: int = 0

    @property
    def active(self) -> bool:
        return self._phase != "idle"

    @property
    def holding(self) -> bool:
        """Standing still facing a target: the camera's frames now are the point of the visit."""
        return self._phase == "hold"

    def pending(self, tracks: list[Track]) -> list[Track]:
        """Tracks to look at again: those never seen whole, and fires never seen whole from within
        ``fire_near_view_m``."""
        return [t for t in tracks if id(t) not in self.done_tracks and t.xs and not seen_well(t, self.fire_near_view_m)]

    def viewpoint(
        self,
        target: tuple[float, float],
        grid: OccupancyGrid,
        costmap: Costmap,
        pose: Pose2D,
        cells: set[tuple[int, int]] | None = None,
        distance_m: float | None = None,
    ) -> tuple[float, float] | None:
        """The nearest free, reachable, low-cost spot ``view_distance_m`` from ``target``; with ``cells`` (an
        unseen surface), the nearest of those from which the camera, facing the target, would see at least half
        as many of them as the best spot does (the nearest side of an object may not be the unseen one: warehouse
        seed 1 looked at a box's seen side and never saw the victim beside it)."""
        # reachable through anything short of lethal (the robot may stand in an inflated zone after a close look),
        # but the viewpoint itself must lie clear of the inflation's core
        cost = traversal_cost(costmap, 0.0, max_cost=252)
        i, j = (int(v) for v in costmap.world_to_cell(pose.x, pose.y))
        h, w = cost.shape
        if not (0 <= i < w and 0 <= j < h):
            return None
        # a robot that ended the exploration stalled in a tight spot stands in the inscribed zone: flood from the
        # nearest open cell, as the planner starts (else nothing is reachable and the sweep is skipped)
        reach = reachable_from(cost, (j, i), max(1, round(0.3 / costmap.resolution_m)))
        if reach is None:
            return None
        dist = self.view_distance_m if distance_m is None else distance_m
        spots: list[tuple[float, float, float, int]] = []  # x, y, distance from the robot, unseen cells in view
        for a in np.linspace(0.0, 2 * math.pi, 16, endpoint=False):
            x = target[0] + dist * math.cos(a)
            y = target[1] + dist * math.sin(a)
            ci, cj = (int(v) for v in grid.world_to_cell(x, y))
            if not (0 <= ci < w and 0 <= cj < h) or grid.data[cj, ci] != FREE or not reach[cj, ci]:
                continue
            if costmap.costs[cj, ci] >= self.max_viewpoint_cost:
                continue
            if not line_of_sight(grid, (x, y), target, self.object_radius_m):
                continue  # something stands between (the hall's fire seen past a pillar: partial views only)
            n = 0
            if cells and self.coverage is not None:
                facing = Pose2D(x, y, math.atan2(target[1] - y, target[0] - x))
                n = len(self.coverage.visible(facing, grid) & cells)
            spots.append((x, y, math.hypot(x - pose.x, y - pose.y), n))
        if not spots:
            return None
        most = max(s[3] for s in spots)
        good = [s for s in spots if s[3] >= 0.5 * most]
        x, y, _, _ = min(good, key=lambda s: s[2])
        return (x, y)

    def step(
        self,
        now: float,
        pose: Pose2D,
        tracks: list[Track],
        grid: OccupancyGrid,
        costmap: Callable[[], Costmap],
        nav: Navigator,
    ) -> Twist | None:
        """A command while inspecting (None: the navigator drives, or nothing left to inspect). ``costmap`` is
        called only when a new target is chosen."""
        if self._phase == "go":
            if nav.goal is None or not nav.goal.done:
                return None
            if nav.goal.status is GoalStatus.SUCCEEDED:
                self._phase, self._until = "face", now + self.face_timeout_s
            else:
                # not there: no turning in place where the robot stopped (it may stand in a tight spot), and
                # the visit counts, so that a target that cannot be reached does not hold the sweep up
                self._phase = "idle"
                self.inspected += 1
        if self._phase == "face":
            assert self._target is not None
            err = wrap_angle(math.atan2(self._target[1] - pose.y, self._target[0] - pose.x) - pose.theta)
            if abs(err) > self.face_tolerance_rad and now < self._until:
                return Twist(0.0, max(-0.8, min(0.8, 1.5 * err)))
            self._phase, self._until = "hold", now + self.hold_s
        if self._phase == "hold":
            if now < self._until:
                return Twist()
            self._phase = "idle"
            self.inspected += 1
        # every target left, nearest first (a greedy tour: random building 7 crossed its 17 m twice, hazards first
        # and then the unseen surfaces, and ran out of time); hazards seen only in part are visited however many
        # visits the sweep has used
        targets: list[tuple[float, float, Track | None, set[tuple[int, int]] | None]] = [
            (float(np.mean(t.xs)), float(np.mean(t.ys)), t, None) for t in self.pending(tracks)
        ]
        if self.coverage is not None and self.inspected < self.max_visits:
            for x, y, surface in self.coverage.unseen_cluster_cells(grid):
                if not any(math.hypot(x - a, y - b) < self.spot_radius_m for a, b in self.done_spots):
                    targets.append((x, y, None, surface))
        targets.sort(key=lambda c: math.hypot(c[0] - pose.x, c[1] - pose.y))
        cm: Costmap | None = None
        for x, y, track, cells in targets:
            if cm is None:
                cm = costmap()  # built once, and only when there is a target
            if track is not None:
                self.done_tracks.add(id(track))
                d = self.fire_view_distance_m if track.kind == "fire" else None
                if self._go((x, y), grid, cm, pose, nav, now, None, d):
                    return None
            else:
                self.done_spots.append((x, y))
                if self._go((x, y), grid, cm, pose, nav, now, cells):
                    return None
        self.finished = True
        return None

    def _go(
        self,
        target: tuple[float, float],
        grid: OccupancyGrid,
        costmap: Costmap,
        pose: Pose2D,
        nav: Navigator,
        now: float,
        cells: set[tuple[int, int]] | None = None,
        distance_m: float | None = None,
    ) -> bool:
        vp = self.viewpoint(target, grid, costmap, pose, cells, distance_m)
        if vp is None:
            return False
        self._target = target
        self._phase = "go"
        nav.navigate_to(vp, now, pose)
        return True
