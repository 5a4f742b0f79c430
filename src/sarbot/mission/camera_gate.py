"""Which camera ticks are worth a frame: render and detect only when the camera looks at something new.

A frame costs a render (about 13 ms) and a detector pass (YOLOv8n: about 25 ms on one core); at 2 Hz over a
whole mission that is most of the budget, and most frames show walls already looked at. The gate takes a frame
when (a) the view holds at least ``min_new_cells`` occupied map cells (object surfaces; victims and fire boxes are
occupied cells to the LiDAR) the camera has not seen yet, or (b) a hazard track lies in the field of view within
range and has fewer than ``max_views`` views (so hazards keep collecting views for the fusion), or has not been
seen well yet (only cut by the image edge, or a fire only from afar: ``inspect.seen_well``; up to three times
``max_views``), or (c)
``max_gap_s`` has passed since the last frame (a safety net for what the map does not hold, such as smoke, which
the LiDAR sees through). The caller may force a frame (the inspector, holding still in front of a hazard, looks
at it on purpose: a random office's fire, seen 16 times cut, was skipped in that hold). Everything it reads is
the stack's own state (map, pose, tracks), so the decisions are deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D, wrap_angle
from sarbot.mission.inspect import CameraCoverage, seen_well
from sarbot.perception.fusion import Track


class CameraGate:
    def __init__(
        self,
        hfov_rad: float,
        range_m: float = 4.0,
        min_new_cells: int = 4,
        max_gap_s: float = 4.0,
        max_views: int = 15,
    ) -> None:
        self.hfov_rad, self.range_m = hfov_rad, range_m
        self.min_new_cells, self.max_gap_s, self.max_views = min_new_cells, max_gap_s, max_views
        self.coverage = CameraCoverage(hfov_rad, range_m)
        self.last_look_s = -math.inf
        self.looks = self.skips = 0

    def _track_in_view(self, camera: Pose2D, tracks: Sequence[Track]) -> bool:
        for t in tracks:
            if len(t.xs) >= self.max_views and (seen_well(t) or len(t.xs) >= 3 * self.max_views):
                continue
            x, y = t.position(True)
            d = math.hypot(x - camera.x, y - camera.y)
            if d <= self.range_m and abs(wrap_angle(math.atan2(y - camera.y, x - camera.x) - camera.theta)) < (
                self.hfov_rad / 2
            ):
                return True
        return False

    def should_look(
        self,
        now_s: float,
        camera: Pose2D,
        grid: OccupancyGrid | None,
        tracks: Sequence[Track],
        force: bool = False,
    ) -> bool:
        look = (
            force
            or grid is None
            or now_s - self.last_look_s >= self.max_gap_s - 1e-9
            or self._track_in_view(camera, tracks)
            or len(self.coverage.visible(camera, grid) - self.coverage.seen) >= self.min_new_cells
        )
        if look:
            self.looks += 1
            self.last_look_s = now_s
            if grid is not None:
                self.coverage.mark(camera, grid)
        else:
            self.skips += 1
        return look
