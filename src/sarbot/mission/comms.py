"""The team's radio: broadcasts that arrive late, or not at all, or only in range.

Each robot broadcasts a :class:`Message` (its map-frame pose, its goal, its map, the hazards it has seen well,
what its camera has seen and looked at) every period. A
message reaches a teammate when the two stood within the radio's range when it was sent (straight-line distance:
walls do not attenuate it here), ``latency_s`` after sending, unless it is dropped (each copy independently, a
draw from the seeded generator). A robot keeps the latest message it has received from each teammate: out of
range it works on what it last heard, and merges anew when it hears again. The range is the simulated world's
physics (true positions), as a radio's reach is; what a robot learns is only what the messages carry.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import FloatArray, Pose2D


@dataclass(frozen=True, slots=True)
class Message:
    sender: int
    sent_s: float
    pose: Pose2D  # map frame
    goal_xy: tuple[float, float] | None
    grid: OccupancyGrid | None
    hazards: tuple[tuple[str, float, float], ...] = ()  # kind, x (m), y (m): the hazards it has seen well
    camera_seen: frozenset[tuple[int, int]] = frozenset()  # map cells its camera has seen (world cell indices)
    looked_at: tuple[tuple[float, float], ...] = ()  # the spots its inspection has visited
    # unknown start poses only: its local submap (its last keyframes' points, its base frame at ``pose``) and,
    # from robot 0, the teammates' frames it has found (robot K: K's map frame in robot 0's)
    submap: FloatArray | None = None
    frames: tuple[tuple[int, Pose2D], ...] = ()
    route: tuple[tuple[float, float], ...] = ()  # the viewpoints it means to visit after its goal (map frame)


@dataclass
class ChannelStats:
    sent: int = 0
    delivered: int = 0
    dropped: int = 0
    out_of_range: int = 0


@dataclass
class Channel:
    """Broadcasts among ``robots`` robots: ``range_m`` (None: unlimited), ``latency_s``, ``drop_prob``."""

    robots: int
    rng: np.random.Generator
    range_m: float | None = None
    latency_s: float = 0.0
    drop_prob: float = 0.0
    stats: ChannelStats = field(default_factory=ChannelStats)
    _queue: list[tuple[float, int, Message]] = field(default_factory=list)  # (arrival s, receiver, message)
    inbox: list[dict[int, Message]] = field(default_factory=list)
    in_touch: list[list[bool]] = field(default_factory=list)  # whether each pair's last broadcast got through

    def __post_init__(self) -> None:
        self.inbox = [{} for _ in range(self.robots)]
        self.in_touch = [[False] * self.robots for _ in range(self.robots)]

    def broadcast(self, message: Message, positions_xy: Sequence[tuple[float, float]]) -> None:
        """``message`` from its sender to every teammate; ``positions_xy``: where each robot stands (the radio's
        reach only)."""
        k = message.sender
        sx, sy = positions_xy[k]
        for r in range(self.robots):
            if r == k:
                continue
            self.stats.sent += 1
            x, y = positions_xy[r]
            if self.range_m is not None and math.hypot(x - sx, y - sy) > self.range_m:
                self.stats.out_of_range += 1
                self.in_touch[r][k] = False
                continue
            if self.drop_prob > 0 and self.rng.random() < self.drop_prob:
                self.stats.dropped += 1
                continue
            self.in_touch[r][k] = True
            self._queue.append((message.sent_s + self.latency_s, r, message))

    def deliver(self, now_s: float) -> None:
        """Every message due by ``now_s`` into its receiver's inbox (a newer one replaces an older one)."""
        due = [q for q in self._queue if q[0] <= now_s + 1e-9]
        if not due:
            return
        self._queue = [q for q in self._queue if q[0] > now_s + 1e-9]
        for _, r, m in due:
            old = self.inbox[r].get(m.sender)
            if old is None or m.sent_s >= old.sent_s:
                self.inbox[r][m.sender] = m
            self.stats.delivered += 1
