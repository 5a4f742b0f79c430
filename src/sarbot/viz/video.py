"""The mission video (``sarbot run --video FILE.gif``): the top-down SLAM map growing, with the robot's estimated
path, the frontier cells, the current goal and the hazards found, and the latest camera frame beside it (a team:
the merged map with every robot's path and pose in its own colour, robot 0's camera).

One frame every ``period_s`` of sim time; frames are drawn on a fixed canvas (the map is letterboxed into it) and
written as an animated GIF with imageio (Pillow) when the mission ends, atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from sarbot.core.snapshot import MissionSnapshot, RobotView
from sarbot.explore.frontier import frontier_cells
from sarbot.viz.maps import TEAM_RGB, draw_markers, draw_path, draw_robot, grid_image

Image = npt.NDArray[np.uint8]
HAZARD_RGB = {"fire": (255, 100, 0), "smoke": (120, 120, 120), "victim": (40, 60, 255)}


def fit(img: Image, w: int, h: int) -> Image:
    """``img`` scaled to fit (w, h), centred on white."""
    s = min(w / img.shape[1], h / img.shape[0])
    nw, nh = max(1, round(img.shape[1] * s)), max(1, round(img.shape[0] * s))
    out = np.full((h, w, 3), 255, dtype=np.uint8)
    y0, x0 = (h - nh) // 2, (w - nw) // 2
    out[y0 : y0 + nh, x0 : x0 + nw] = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA)
    return out


class VideoSink:
    def __init__(self, path: str | os.PathLike[str], period_s: float = 2.0, height_px: int = 360) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".gif":
            raise ValueError(f"{self.path}: the mission video is an animated GIF (give a .gif path)")
        self.period_s, self.h = period_s, height_px
        self.frames: list[Image] = []
        self._next = 0.0

    def due(self, time_s: float) -> bool:
        """Whether a frame is due at sim time ``time_s`` (one every ``period_s``)."""
        return time_s >= self._next - 1e-9

    def add(self, snap: MissionSnapshot) -> None:
        """Draw ``snap`` as the next frame (nothing before the first map)."""
        if snap.grid is None:
            return
        self._next = snap.time_s + self.period_s
        self.frames.append(self.frame(snap))

    def frame(self, snap: MissionSnapshot) -> Image:
        grid = snap.grid
        assert grid is not None
        img = grid_image(grid, 2)
        fr = np.flipud(frontier_cells(grid.data))  # grid_image draws row 0 at the bottom
        img[np.kron(fr, np.ones((2, 2), dtype=bool))] = (0, 200, 220)
        robots = snap.team or (RobotView(snap.pose, snap.path, snap.goal_xy),)
        for k, r in enumerate(robots):
            colour = TEAM_RGB[k % len(TEAM_RGB)] if snap.team else (200, 40, 40)
            draw_path(img, grid, 2, [(p.x, p.y) for _, p in r.path], colour, 1)
            if r.goal_xy is not None:
                draw_markers(img, grid, 2, [r.goal_xy], (230, 0, 230))
        for h in snap.hazards:
            draw_markers(img, grid, 2, [(h.x_m, h.y_m)], HAZARD_RGB.get(h.kind, (0, 0, 0)))
        for k, r in enumerate(robots):
            colour = TEAM_RGB[k % len(TEAM_RGB)] if snap.team else (200, 40, 40)
            draw_robot(img, grid, 2, r.pose.x, r.pose.y, r.pose.theta, colour)
        left = fit(img, self.h, self.h)
        cam = snap.rgb if snap.rgb is not None else np.zeros((480, 640, 3), np.uint8)
        right = fit(cam, round(self.h * 4 / 3), self.h)
        frame = np.hstack([left, right])
        cv2.putText(frame, f"t = {snap.time_s:5.0f} s", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
        return frame

    def close(self) -> None:
        """Write the GIF (encoded in memory, then written atomically: never a half-written or stray file)."""
        import imageio.v3 as iio

        from sarbot.core.atomic import atomic_write_bytes

        if not self.frames:
            return
        data = iio.imwrite("<bytes>", np.stack(self.frames), extension=".gif", duration=200, loop=0)
        atomic_write_bytes(self.path, data)
