"""Where a teammate's map lies in this robot's: known from the start poses, or found by matching maps.

With known start poses (``team.known_starts``, the default) every robot's map is in the building's frame and a
teammate's message is used as it comes. Without them each robot's SLAM starts in its own frame (its start pose
is its origin) and robot 0, the team's anchor, finds each teammate's frame in its own: every ``align_period_s``
it places the teammate's latest local submap (the points of its last keyframes, sent with its messages) in its
own map by a global match (:func:`~sarbot.slam.align.global_match`) and votes (:class:`~sarbot.slam.align.
FrameVotes`); once a teammate's frame is accepted robot 0 broadcasts it, and every robot derives the frames of
the others from robot 0's (robot K: robot J's frame is T_0K^-1 T_0J). Until a teammate's frame is known, its
messages are set aside: the robot explores as if alone.

:meth:`TeamFrames.local` turns a message into this robot's frame: pose, goal, map (resampled), hazards, camera
cells and looked-at spots; results are cached per message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import FloatArray, Pose2D
from sarbot.mission.comms import Message
from sarbot.slam.align import FrameVotes, global_match, map_conflict, occupied_points, warp_grid

IDENTITY = Pose2D.identity()


def submap_points(points_map: FloatArray, pose: Pose2D, cell_m: float = 0.05, most: int = 400) -> FloatArray:
    """Map-frame points as seen from ``pose`` (its base frame), one per ``cell_m`` cell, at most ``most`` (an
    even stride: deterministic)."""
    if not len(points_map):
        return np.zeros((0, 2))
    local = pose.inverse().transform_points(points_map)
    _, keep = np.unique(np.floor(local / cell_m).astype(np.int64), axis=0, return_index=True)
    local = local[np.sort(keep)]
    step = max(1, math.ceil(len(local) / most))
    return np.asarray(local[::step], dtype=np.float64)


@dataclass
class TeamFrames:
    """The frames of robot ``index``'s teammates in its own frame."""

    index: int
    known_starts: bool = True
    align_period_s: float = 10.0
    min_score: float = 0.6
    max_ambiguity: float = 0.9
    max_conflict: float = 0.05  # of the occupied cells both maps know, the share the other calls free
    min_overlap_cells: int = 200
    refuted: int = 0
    votes: dict[int, FrameVotes] = field(default_factory=dict)  # robot 0: per teammate
    from_anchor: dict[int, Pose2D] = field(default_factory=dict)  # robot K: T_0J as robot 0 last sent them
    attempts: int = 0
    found_s: dict[int, float] = field(default_factory=dict)  # robot 0: when each teammate's frame was accepted
    _next_try: dict[int, float] = field(default_factory=dict)
    _cache: dict[int, tuple[int, Pose2D, Message]] = field(default_factory=dict)

    def frame_of(self, sender: int) -> Pose2D | None:
        """The sender's map frame in this robot's (None: not known yet)."""
        if self.known_starts:
            return IDENTITY
        if self.index == 0:
            v = self.votes.get(sender)
            return v.accepted if v is not None else None
        mine = self.from_anchor.get(self.index)
        if mine is None:
            return None
        if sender == 0:
            return mine.inverse()
        theirs = self.from_anchor.get(sender)
        return None if theirs is None else mine.inverse().compose(theirs)

    def accepted(self) -> dict[int, Pose2D]:
        """Robot 0's accepted frames of its teammates (what it broadcasts)."""
        return {k: v.accepted for k, v in self.votes.items() if v.accepted is not None}

    def hear(self, messages: list[Message]) -> list[Message]:
        """The messages whose sender's frame is known, in this robot's frame."""
        for m in messages:
            if m.sender == 0 and m.frames:
                self.from_anchor = dict(m.frames)
        out = []
        for m in messages:
            frame = self.frame_of(m.sender)
            if frame is None:
                continue
            if frame is IDENTITY:
                out.append(m)
                continue
            cached = self._cache.get(m.sender)
            if cached is None or cached[0] != id(m) or cached[1] != frame:
                cached = (id(m), frame, _moved(m, frame))
                self._cache[m.sender] = cached
            out.append(cached[2])
        return out

    def align(self, now_s: float, own_map_points: FloatArray, messages: list[Message], own_grid: OccupancyGrid) -> None:
        """Robot 0: one global match per teammate whose frame is still open and whose turn it is; a frame the
        votes accept must also make the two maps agree."""
        if self.known_starts or self.index != 0:
            return
        for m in messages:
            votes = self.votes.setdefault(m.sender, FrameVotes())
            if votes.accepted is not None or m.submap is None or len(m.submap) < 30:
                continue
            if now_s < self._next_try.get(m.sender, 0.0):
                continue
            self._next_try[m.sender] = now_s + self.align_period_s
            self.attempts += 1
            result = global_match(own_map_points, m.submap)
            if result.score < self.min_score or result.ambiguity > self.max_ambiguity:
                continue
            # the submap is around the sender's pose in its own frame: its frame in ours
            frame = votes.add(result.pose.compose(m.pose.inverse()), (m.pose.x, m.pose.y), result.score)
            if frame is None or m.grid is None:
                continue
            conflict, overlap = map_conflict(own_grid, warp_grid(m.grid, frame))
            if overlap < self.min_overlap_cells:
                votes.accepted = None  # too little seen in common to check: wait for more
            elif conflict > self.max_conflict:
                votes.refute(frame)
                self.refuted += 1
            else:
                self.found_s.setdefault(m.sender, now_s)


def _moved(m: Message, a_T_b: Pose2D) -> Message:
    """A message from frame B brought into frame A."""
    goal = None
    if m.goal_xy is not None:
        gx, gy = a_T_b.transform_points(np.array([m.goal_xy]))[0]
        goal = (float(gx), float(gy))
    where = a_T_b.transform_points(np.array([h[1:] for h in m.hazards], dtype=np.float64).reshape(-1, 2))
    hazards = tuple((k, float(p[0]), float(p[1])) for (k, _, _), p in zip(m.hazards, where, strict=True))
    looked = tuple((float(p[0]), float(p[1])) for p in a_T_b.transform_points(np.array(m.looked_at).reshape(-1, 2)))
    route = tuple((float(p[0]), float(p[1])) for p in a_T_b.transform_points(np.array(m.route).reshape(-1, 2)))
    seen: frozenset[tuple[int, int]] = frozenset()
    if m.camera_seen and m.grid is not None:
        r = m.grid.resolution_m
        cells = np.array(sorted(m.camera_seen), dtype=np.float64)
        moved = a_T_b.transform_points((cells + 0.5) * r)
        seen = frozenset((int(i), int(j)) for i, j in np.floor(moved / r).astype(np.int64))
    return replace(
        m,
        pose=a_T_b.compose(m.pose),
        goal_xy=goal,
        grid=warp_grid(m.grid, a_T_b) if m.grid is not None else None,
        hazards=hazards,
        camera_seen=seen,
        looked_at=looked,
        route=route,
    )


__all__ = ["TeamFrames", "occupied_points", "submap_points"]
