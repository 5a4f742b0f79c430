"""Hazard inspection: after exploration, go and look again at every hazard seen only in part.

A partial view (the object cut by the image edge, or half hidden) gives a biased position. For each such track
the inspector picks a viewpoint 1.8 m from the estimate with a clear line of approach (free, low-cost, reachable
map cells), drives there with the navigator, turns to face the estimate and holds still for the camera; then the
next one. Each track is inspected once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sarbot.core.grid import FREE, OccupancyGrid
from sarbot.core.messages import Twist
from sarbot.core.transforms import Pose2D, wrap_angle
from sarbot.nav.costmap import Costmap
from sarbot.nav.navigator import Navigator
from sarbot.nav.planner import reachable, traversal_cost
from sarbot.perception.fusion import Track


@dataclass
class Inspector:
    view_distance_m: float = 1.8
    face_tolerance_rad: float = math.radians(3.0)
    face_timeout_s: float = 6.0
    hold_s: float = 1.5
    done_tracks: set[int] = field(default_factory=set)
    _target: tuple[float, float] | None = None
    _phase: str = "idle"  # idle -> go -> face -> hold
    _until: float = 0.0
    inspected: int = 0

    @property
    def active(self) -> bool:
        return self._phase != "idle"

    def pending(self, tracks: list[Track]) -> list[Track]:
        return [t for t in tracks if id(t) not in self.done_tracks and t.xs and not any(t.whole)]

    def viewpoint(
        self, target: tuple[float, float], grid: OccupancyGrid, costmap: Costmap, pose: Pose2D
    ) -> tuple[float, float] | None:
        cost = traversal_cost(costmap, 0.0, max_cost=200)
        i, j = (int(v) for v in costmap.world_to_cell(pose.x, pose.y))
        h, w = cost.shape
        if not (0 <= i < w and 0 <= j < h):
            return None
        reach = reachable(cost, (j, i))
        best, best_d = None, math.inf
        for a in np.linspace(0.0, 2 * math.pi, 16, endpoint=False):
            x = target[0] + self.view_distance_m * math.cos(a)
            y = target[1] + self.view_distance_m * math.sin(a)
            ci, cj = (int(v) for v in grid.world_to_cell(x, y))
            if not (0 <= ci < w and 0 <= cj < h) or grid.data[cj, ci] != FREE or not reach[cj, ci]:
                continue
            d = math.hypot(x - pose.x, y - pose.y)
            if d < best_d:
                best, best_d = (x, y), d
        return best

    def step(
        self, now: float, pose: Pose2D, tracks: list[Track], grid: OccupancyGrid, costmap: Costmap, nav: Navigator
    ) -> Twist | None:
        """A command while inspecting (None: the navigator drives, or nothing left to inspect)."""
        if self._phase == "go":
            if nav.goal is None or not nav.goal.done:
                return None
            self._phase, self._until = "face", now + self.face_timeout_s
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
        for t in self.pending(tracks):
            self.done_tracks.add(id(t))
            target = (float(np.mean(t.xs)), float(np.mean(t.ys)))
            vp = self.viewpoint(target, grid, costmap, pose)
            if vp is None:
                continue
            self._target = target
            self._phase = "go"
            nav.navigate_to(vp, now, pose)
            return None
        return None
