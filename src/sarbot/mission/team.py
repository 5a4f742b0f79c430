"""A team (``sarbot run --robots N``): N robots explore one building together, sharing maps, goals and hazards.

Every robot runs the whole single-robot stack (:class:`~sarbot.mission.runner.Mission`: its own SLAM, navigator,
explorer, perception) on its own simulated Waffle of one shared world (:class:`~sarbot.sim.team.SimTeam`); a
:class:`TeamMember` adds what a team needs, each from what the radio (:mod:`sarbot.mission.comms`) brought:

- **maps**: with known start poses every SLAM map is in the building's frame; a robot explores and plans on its
  own map merged with the maps it last heard from its teammates (:func:`~sarbot.slam.merge.merge_grids`);
- **goals**: each robot's explorer discounts frontier goals near the goals its teammates of lower index last
  announced (Burgard et al. 2005's utility reduction in their order of assignment: ``Context.claim_factor``), so
  that the team spreads out and no two robots keep trading a goal;
- **each other**: LiDAR returns on a teammate (within its footprint, grown by how far it can have driven since it
  was heard) are dropped before SLAM, so that robots do not map each other as walls, and are kept for the local
  planner, which steers around them; in a narrow passage the robot of higher index gives way (stops) to a
  teammate of lower index that comes within ``yield_distance_m`` ahead of it, for at most ``yield_max_s``;
- **hazards**: what a teammate's camera has seen, the spots it has looked at and the hazards it has seen well
  count for the robot's own inspection after exploring (no robot looks again at what another saw); the report
  fuses the robots' hazards: one report per hazard, whoever saw it (:func:`fuse_hazards`).

A robot that has finished waits where it stands; the team's mission ends when every robot has finished or at the
time limit. The team's coverage is measured on the merge of every robot's own map.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.messages import LaserScan, Twist
from sarbot.core.robot import Observation
from sarbot.core.snapshot import MissionSnapshot, RobotView
from sarbot.core.transforms import Pose2D
from sarbot.mission.comms import Channel, Message
from sarbot.mission.config import MissionConfig
from sarbot.mission.inspect import seen_well
from sarbot.mission.metrics import CoverageMeter
from sarbot.mission.runner import Mission, describe_error
from sarbot.mission.team_frames import TeamFrames, occupied_points, submap_points
from sarbot.perception.node import DetectionEvent
from sarbot.sim.team import SimTeam
from sarbot.slam.align import warp_grid
from sarbot.slam.merge import merge_grids
from sarbot.world.geometry import rasterize
from sarbot.world.placement import team_starts
from sarbot.world.scenario import Scenario

MAX_SPEED_MPS = 0.26  # the Waffle's: how far a teammate can have moved since it was heard


class TeamMember(Mission):
    """Robot ``index`` of ``team``: the single-robot mission with the team's maps, claims and manners."""

    def __init__(self, team: TeamMission, index: int, truth_origin: Pose2D, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.team, self.index = team, index
        self.truth_origin = truth_origin  # where its map's frame lies in the building (metrics only)
        self.frames = TeamFrames(index, self.cfg.team.known_starts)
        self.finished = False
        self.own_grid: OccupancyGrid | None = None  # this robot's own SLAM map (what it broadcasts)
        self.yields = 0  # times it gave way
        self._yield_since: float | None = None
        self._masked_stamp = -math.inf
        self._masked: LaserScan | None = None
        self._mate_points = np.zeros((0, 2))  # the latest sweep's returns on teammates, map frame
        self._shared: dict[int, Message] = {}  # per teammate, the message whose views the inspection holds

    def heard(self) -> list[Message]:
        """The latest message from each teammate whose frame it knows, by index, in its own frame."""
        return self.frames.hear(self.raw_heard())

    def raw_heard(self) -> list[Message]:
        """The latest message from each teammate as it came (the sender's frame)."""
        return [m for _, m in sorted(self.team.channel.inbox[self.index].items())]

    def _true_pose(self) -> Pose2D:
        return self.truth_origin.inverse().compose(super()._true_pose())

    def align(self, now: float) -> None:
        """Robot 0 without known starts: try to find its teammates' frames (SLAM's CPU)."""
        if self.own_grid is None:
            return
        t0 = time.thread_time()
        self.frames.align(now, occupied_points(self.own_grid), self.raw_heard(), self.own_grid)
        self.log.cpu_s["slam"] += time.thread_time() - t0

    def _map(self) -> OccupancyGrid:
        self.own_grid = self.slam.map()
        others = [m.grid for m in self.heard() if m.grid is not None]
        return merge_grids([self.own_grid, *others]) if others else self.own_grid

    def _observe(self) -> Observation:
        """The observation with the sweep's returns on teammates removed (NaN: no reading), once per sweep."""
        obs = super()._observe()
        if obs.scan is None or obs.scan_odometry is None:
            return obs
        if obs.scan.stamp_s != self._masked_stamp:
            self._masked_stamp = obs.scan.stamp_s
            self._masked = self._mask_teammates(obs)
        return replace(obs, scan=self._masked)

    def _mask_teammates(self, obs: Observation) -> LaserScan:
        assert obs.scan is not None and obs.scan_odometry is not None
        mates = self.heard()
        self._mate_points = np.zeros((0, 2))
        if not mates:
            return obs.scan
        # where the robot stood at this sweep: the SLAM pose at the last one plus the odometry between
        prior = self.slam.pose
        if self.last_scan is not None:
            prior = prior.compose(self.last_scan[1].pose.between(obs.scan_odometry.pose))
        scan = obs.scan
        a = scan.angles_rad
        r = scan.ranges_m
        ok = np.isfinite(r)
        local = np.stack([np.where(ok, r, 0.0) * np.cos(a), np.where(ok, r, 0.0) * np.sin(a)], axis=1)
        xy = prior.compose(self.base_T_scan).transform_points(local)
        hit = np.zeros(len(r), dtype=bool)
        tp = self.cfg.team
        for m in mates:
            reach = tp.teammate_radius_m + min(1.0, MAX_SPEED_MPS * max(0.0, obs.scan.stamp_s - m.sent_s))
            hit |= ok & (np.hypot(xy[:, 0] - m.pose.x, xy[:, 1] - m.pose.y) < reach)
        if not hit.any():
            return scan
        self._mate_points = xy[hit]
        ranges = r.copy()
        ranges[hit] = np.nan
        return replace(scan, ranges_m=ranges)

    def _sense(self) -> None:
        super()._sense()
        if self._scan_xy is not None and len(self._mate_points):
            # the local planner still steers around teammates (their returns, not the SLAM's map)
            self._scan_xy = np.concatenate([self._scan_xy, self._mate_points])

    def _decide(self, now: float) -> Twist:
        heard = self.heard()
        # claims in order of priority (Burgard et al.'s sequential assignment): a robot leaves the goals of the
        # teammates of lower index, never the other way round, so that two robots never keep trading a goal
        self.explorer.claims = tuple(
            xy for m in heard if m.goal_xy is not None and m.sender < self.index for xy in (m.goal_xy, *m.route)
        )
        self.explorer.teammates = tuple((m.pose.x, m.pose.y) for m in heard)
        self.explorer.partners = tuple((m.pose.x, m.pose.y) for m in heard if m.goal_xy is not None)
        if self.perception is not None and self.explorer.done:
            self._share_inspection(heard)
        cmd = super()._decide(now)
        if self._gives_way(now, heard):
            return Twist()
        return cmd

    def _gives_way(self, now: float, heard: list[Message]) -> bool:
        """Whether to stand still for a teammate of lower index close ahead (at most ``yield_max_s`` at a time)."""
        tp = self.cfg.team
        pose = self.pose()
        ahead = False
        for m in heard:
            if m.sender >= self.index:
                continue
            dx, dy = m.pose.x - pose.x, m.pose.y - pose.y
            bearing = math.remainder(math.atan2(dy, dx) - pose.theta, 2 * math.pi)
            if math.hypot(dx, dy) < tp.yield_distance_m and abs(bearing) < math.radians(tp.yield_cone_deg):
                ahead = True
        if not ahead:
            if self._yield_since is not None:
                self.nav.held(now, pose)
            self._yield_since = None
            return False
        if self._yield_since is None:
            self._yield_since = now
            self.yields += 1
        return now - self._yield_since <= tp.yield_max_s  # after that the local planner takes it past

    def _share_inspection(self, heard: list[Message]) -> None:
        """The teammates' camera views, looked-at spots and well-seen hazards into the robot's inspection."""
        ins = self.inspector
        assert self.perception is not None
        for m in heard:
            if self._shared.get(m.sender) is m:
                continue  # this message's views are in already (the control loop asks 10 times a second)
            self._shared[m.sender] = m
            if ins.coverage is not None and m.camera_seen:
                ins.coverage.seen |= m.camera_seen
            ins.done_spots.extend(xy for xy in m.looked_at if xy not in ins.done_spots)
        well = [h for m in heard for h in m.hazards]
        radius = self.cfg.team.fuse_radius_m
        for t in self.perception.tracker.tracks:
            if id(t) in ins.done_tracks or not t.xs:
                continue
            x, y = float(np.mean(t.xs)), float(np.mean(t.ys))
            if any(k == t.kind and math.hypot(x - hx, y - hy) < radius for k, hx, hy in well):
                ins.done_tracks.add(id(t))  # a teammate has seen it well

    def message(self, now: float) -> Message:
        goal = self.nav.goal
        goal_xy = goal.goal_xy if goal is not None and not goal.done and not self.finished else None
        current = self.explorer.current
        route = current.route if goal_xy is not None and current is not None else ()
        hazards: tuple[tuple[str, float, float], ...] = ()
        seen: frozenset[tuple[int, int]] = frozenset()
        if self.perception is not None:
            near = self.inspector.fire_near_view_m
            hazards = tuple(
                (t.kind, float(np.mean(t.xs)), float(np.mean(t.ys)))
                for t in self.perception.tracker.tracks
                if t.xs and seen_well(t, near)
            )
            if self.inspector.coverage is not None:
                seen = frozenset(self.inspector.coverage.seen)
        looked = tuple(self.inspector.done_spots)
        submap = None
        if not self.frames.known_starts and self.slam.keyframes:
            n = len(self.slam.keyframes)
            submap = submap_points(self.slam.reference_points(range(max(0, n - 15), n)), self.slam.pose)
        return Message(
            self.index,
            now,
            self.slam.pose if submap is not None else self.pose(),
            goal_xy,
            self.own_grid,
            hazards,
            seen,
            looked,
            submap,
            tuple(sorted(self.frames.accepted().items())),
            route,
        )


@dataclass
class TeamLog:
    coverage: list[tuple[float, float]] = field(default_factory=list)
    termination: str = "time_limit"
    wall_s: float = 0.0
    sim_cpu_s: float = 0.0
    error: dict[str, Any] | None = None


class TeamMission:
    """``robots`` robots in ``scenario`` (starts: the scenario's ``robots`` or the placement rule), one seed for the
    whole team."""

    def __init__(
        self,
        scenario: Scenario,
        strategy: str,
        seed: int,
        robots: int,
        config: MissionConfig | None = None,
        camera: bool = True,
        on_detection: Callable[[DetectionEvent], None] | None = None,
    ) -> None:
        self.scenario, self.strategy, self.seed = scenario, strategy, seed
        self.cfg = config or MissionConfig()
        self._wall0 = time.perf_counter()
        rng = np.random.default_rng(seed)
        self.starts = [Pose2D(*s) for s in team_starts(scenario, robots)]
        # known starts: every SLAM starts at its robot's start in the building's frame; else robot 0's does (the
        # team's frame), and each other robot's at its own origin
        known = self.cfg.team.known_starts
        own_frame = [not known and k > 0 for k in range(len(self.starts))]  # a SLAM at its own origin
        sim_rngs = [np.random.default_rng(rng.integers(2**63)) for _ in self.starts]
        self.sim = SimTeam(scenario, self.starts, self.cfg.sim, sim_rngs)
        self.members = [
            TeamMember(
                self,
                k,
                self.starts[k] if own_frame[k] else Pose2D.identity(),  # its map's frame in the building
                scenario,
                strategy,
                int(rng.integers(2**31)),
                self.cfg,
                camera,
                on_detection,
                robot=self.sim.robots[k],
                start=Pose2D.identity() if own_frame[k] else self.starts[k],
                measure_coverage=False,
            )
            for k in range(len(self.starts))
        ]
        c = self.cfg.team.comms
        self.channel = Channel(
            len(self.starts), np.random.default_rng(rng.integers(2**63)), c.range_m, c.latency_s, c.drop_prob
        )
        self.meter = CoverageMeter(rasterize(scenario), self.starts[0])  # metrics only
        self.log = TeamLog()
        self.grid: OccupancyGrid | None = None  # every robot's own map merged (the report's map)

    @property
    def time_s(self) -> float:
        return self.sim.time_s

    def team_frame(self, k: int) -> Pose2D | None:
        """Robot k's map frame in the team's (robot 0's; None: not found)."""
        return Pose2D.identity() if k == 0 else self.members[0].frames.frame_of(k)

    def team_map(self) -> OccupancyGrid | None:
        """Every robot's own map whose frame is known, merged in the team's frame."""
        grids = []
        for m in self.members:
            frame = self.team_frame(m.index)
            if m.own_grid is None or frame is None:
                continue
            grids.append(m.own_grid if frame == Pose2D.identity() else warp_grid(m.own_grid, frame))
        return merge_grids(grids) if grids else None

    def _broadcast(self, now: float) -> None:
        where = [(r.ground_truth().pose.x, r.ground_truth().pose.y) for r in self.sim.robots]  # the radio's reach
        if not self.cfg.team.known_starts:
            self.members[0].align(now)
        for m in self.members:
            if "slam" in m.log.startup:
                self.channel.broadcast(m.message(now), where)

    def run(self, max_time_s: float, on_tick: Callable[[TeamMission], None] | None = None) -> TeamLog:
        cfg = self.cfg
        period = 1.0 / cfg.rates.control_hz
        next_cov = next_msg = 0.0
        try:
            while self.time_s < max_time_s - 1e-9:
                now = self.time_s
                self.channel.deliver(now)
                for m in self.members:
                    cmd = None if m.finished else m.step(now)
                    if cmd is None:
                        m.finished = True
                        cmd = Twist()
                    m.robot.command(cmd)
                if now >= next_msg - 1e-9:
                    self._broadcast(now)
                    next_msg = now + cfg.team.comms.period_s
                if now >= next_cov - 1e-9:
                    self.grid = self.team_map()
                    if self.grid is not None:
                        self.log.coverage.append((round(now, 3), self.meter.measure(self.grid)))
                    next_cov = now + cfg.rates.coverage_sample_s
                if all(m.finished for m in self.members):
                    self.log.termination = self.members[0].log.termination
                    break
                t0 = time.thread_time()
                self.sim.advance(period)
                self.log.sim_cpu_s += time.thread_time() - t0
                if on_tick is not None:
                    on_tick(self)
        except KeyboardInterrupt:
            self.log.termination = "interrupted"
        except (Exception, SystemExit) as exc:
            self.log.termination = "error"
            self.log.error = describe_error(exc)
        for m in self.members:
            m.finish()
        self.grid = self.team_map()
        if self.grid is not None:
            self.log.coverage.append((round(self.time_s, 3), self.meter.measure(self.grid)))
        self.log.wall_s = time.perf_counter() - self._wall0
        return self.log

    def snapshot(self) -> MissionSnapshot:
        """The team now, as data: the team's map, robot 0's fields, every robot's view."""
        first = self.members[0].snapshot()
        views = tuple(
            RobotView(m.pose(), m.log.estimate, m.nav.goal.goal_xy if m.nav.goal and not m.nav.goal.done else None)
            for m in self.members
        )
        hazards = tuple(h for m in self.members if m.perception is not None for h in m.perception.hazards())
        return replace(first, grid=self.grid, hazards=hazards, team=views)

    def close(self) -> None:
        self.sim.close()


def fuse_hazards(
    reports: Sequence[tuple[int, str, float, float, int]], radius_m: float
) -> list[tuple[str, float, float, int, tuple[int, ...]]]:
    """One hazard per group of robots' reports (robot, kind, x, y, views) of one kind within ``radius_m`` of the
    group's view-weighted mean: (kind, x, y, views, robots that reported it). Greedy, most-viewed reports first."""
    out: list[list[Any]] = []  # kind, sum x*views, sum y*views, views, robots
    for robot, kind, x, y, views in sorted(reports, key=lambda r: (-r[4], r[0], r[1], r[2], r[3])):
        w = max(1, views)
        for h in out:
            if h[0] == kind and math.hypot(h[1] / h[3] - x, h[2] / h[3] - y) < radius_m:
                h[1] += x * w
                h[2] += y * w
                h[3] += w
                h[4].add(robot)
                break
        else:
            out.append([kind, x * w, y * w, w, {robot}])
    return [(k, sx / n, sy / n, n, tuple(sorted(rs))) for k, sx, sy, n, rs in out]
