"""The navigator: goal handles, the global path searched again at 1 Hz (or, ``path_age_per_m_s``, only when it no
longer holds or has grown old for its length: Nav2's "replan only if the path becomes invalid" tree), DWA at the
control rate, progress and goal checks, and recovery behaviours (Nav2's behaviour tree "NavigateToPose with
recovery", as a small state machine).

States of a goal: active -> succeeded | failed(reason) | cancelled. While active, a failed plan or no progress
(less than ``progress_m`` in ``progress_window_s``) starts the recovery sequence: clear the scan obstacles from
the costmap and replan, spin in place, back up, wait (where a spin or a backup would itself touch something: the
arc that gains the most clearance, :func:`~sarbot.nav.dwa.clearing_twist`, else wait); a goal whose recoveries
are exhausted fails with a reason, so the robot never spins forever. A stall also closes the next stretch of its
path to the planner for a while (advice: used only while another way exists), so that the robot does not drive
back into a spot it could not get through.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

from sarbot.core.grid import OccupancyGrid
from sarbot.core.messages import Twist
from sarbot.core.transforms import Pose2D, wrap_angle
from sarbot.nav.controllers import make_controller
from sarbot.nav.costmap import MAX_NON_OBSTACLE, Costmap, CostmapUpdater
from sarbot.nav.dwa import DwaParams, clearing_twist
from sarbot.nav.planner import Path, PlanningError, plan

FloatArray = npt.NDArray[np.float64]


STALLED = "stalled within the stalled-goal tolerance"  # the reason of a goal reached by stalling near it


class GoalStatus(Enum):
    ACTIVE = "active"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


@dataclass
class GoalHandle:
    id: int
    goal_xy: tuple[float, float]
    sent_s: float
    status: GoalStatus = GoalStatus.ACTIVE
    reason: str = ""
    recoveries: int = 0
    yaw_rad: float | None = None  # optional final heading
    stalled_tolerance_m: float | None = None  # this goal's stalled-goal tolerance (None: the navigator's)

    @property
    def done(self) -> bool:
        return self.status is not GoalStatus.ACTIVE


_START_SNAP_M = 0.3  # the planner's start tolerance (nav.planner.plan)


@dataclass(frozen=True, slots=True)
class NavParams:
    planner: str = "dijkstra"
    replan_period_s: float = 1.0  # the costmap's refresh and the path's check
    # a path that still holds (no cell of it ahead blocked or closed, the robot near it) is searched again once it
    # is ``path_age_per_m_s`` per metre of its length old, at least every period and at most ``path_max_age_s``
    # (Nav2's "replan only if the path becomes invalid" tree, with a periodic search besides; 0 s per metre:
    # every period, as Nav2's default tree). A search's cost grows with the square of the path's length (the
    # ellipse between robot and goal it must cover), the largest cost of a large building's late mission
    path_age_per_m_s: float = 0.0
    path_max_age_s: float = 10.0
    path_deviation_m: float = 0.5  # a robot this far from its path (a recovery, a wide detour) plans again
    # ... and so does a path whose cost ahead (step length x (1 + cost_weight x cost / 252), the planner's) rose by
    # more than this share since it was planned: obstacles seen since then beside it, which a search would keep to
    # the middle of the passage from
    path_cost_rise: float = 0.1
    goal_tolerance_m: float = 0.15
    # a robot that stops making progress this close to its goal has reached it (Nav2's goal checker takes 0.25 m):
    # office seed 2 stalled 22 cm from a goal by a wall and failed it after four recoveries
    stalled_goal_tolerance_m: float = 0.3
    yaw_tolerance_rad: float = 0.1
    controller: str = "dwa"  # local planner, by name (see nav.controllers)
    goal_snap_m: float = 0.6
    inscribed_radius_m: float = 0.23  # the footprint's covering circle (0.21 m, see DwaParams) + 2 cm for the grid
    plan_max_cost: int = 220  # the planner keeps out of cells at or above this cost (about 3.5 cm more margin)
    inflation_radius_m: float = 0.8
    cost_scaling: float = 4.0
    cost_weight: float = 3.0
    unknown_is_lethal: bool = False
    progress_m: float = 0.5
    progress_window_s: float = 10.0
    max_recoveries: int = 4
    spin_rad: float = math.pi
    spin_speed_radps: float = 1.2
    backup_m: float = 0.2
    backup_speed_mps: float = 0.08
    wait_s: float = 1.0
    goal_timeout_s: float = 180.0
    # a stall closes the next stretch of its path to the planner for a while, so that the replan (and later goals)
    # look for another way instead of driving back into the spot the controller could not get through (0: off)
    stall_keep_out_m: float = 0.5
    stall_keep_out_s: float = 300.0
    dwa: DwaParams = field(default_factory=DwaParams)


@dataclass
class NavStats:
    goals_sent: int = 0
    goals_succeeded: int = 0
    goals_failed: int = 0
    goals_cancelled: int = 0
    recovery_events: int = 0
    goal_distance_sum_m: float = 0.0
    plans: int = 0
    keep_outs: int = 0  # stretches of path closed to the planner after a stall
    failures: dict[str, int] = field(default_factory=dict)

    @property
    def mean_goal_distance_m(self) -> float:
        return self.goal_distance_sum_m / self.goals_sent if self.goals_sent else 0.0


@dataclass
class _Recovery:
    kind: str  # "spin", "backup", "clear", "wait"
    until_s: float
    start_pose: Pose2D
    direction: float = 1.0
    twist: tuple[float, float] = (0.0, 0.0)  # "clear": the arc that gains clearance (m/s, rad/s)


class Navigator:
    """Call :meth:`navigate_to`, then :meth:`update` every control period with the latest pose and map."""

    def __init__(self, params: NavParams | None = None) -> None:
        self.p = params or NavParams()
        self.stats = NavStats()
        self._ids = itertools.count(1)
        self.goal: GoalHandle | None = None
        self.path: Path | None = None
        self.costmap: Costmap | None = None
        self._costmaps = CostmapUpdater(self.p.inscribed_radius_m, self.p.inflation_radius_m, self.p.cost_scaling)
        self._last_plan_s = -math.inf
        self._last_check_s = -math.inf
        self._path_costs: npt.NDArray[np.uint8] | None = None  # the costmap's costs at the path's points, as planned
        self._progress_ref: tuple[float, Pose2D] | None = None
        self._recovery: _Recovery | None = None
        self._recovery_step = 0
        self._v = self._w = 0.0
        self._clear_scan = False
        self._scan_xy: FloatArray | None = None
        self._aligning = False
        self._controller = make_controller(self.p.controller)
        self._keep_out: list[tuple[float, FloatArray]] = []  # (until_s, world points closed to the planner)

    # --- goals ----------------------------------------------------------------------------------------------
    def navigate_to(
        self,
        goal_xy: tuple[float, float],
        now_s: float,
        pose: Pose2D,
        yaw_rad: float | None = None,
        stalled_tolerance_m: float | None = None,
    ) -> GoalHandle:
        """Start a goal (cancelling a running one); with ``yaw_rad`` the robot also turns to that heading; with
        ``stalled_tolerance_m`` a stall that close to the goal reaches it once a recovery has tried to get nearer
        (a frontier goal needs the robot near it, in LiDAR range, not on it)."""
        if self.goal is not None and not self.goal.done:
            self._finish(GoalStatus.CANCELLED, "preempted by a new goal")
        self.goal = GoalHandle(
            next(self._ids), goal_xy, now_s, yaw_rad=yaw_rad, stalled_tolerance_m=stalled_tolerance_m
        )
        self.stats.goals_sent += 1
        self.stats.goal_distance_sum_m += math.hypot(goal_xy[0] - pose.x, goal_xy[1] - pose.y)
        self.path = None
        self._last_plan_s = -math.inf
        self._progress_ref = (now_s, pose)
        self._recovery = None
        self._recovery_step = 0
        return self.goal

    def cancel(self) -> None:
        if self.goal is not None and not self.goal.done:
            self._finish(GoalStatus.CANCELLED, "cancelled")

    def _finish(self, status: GoalStatus, reason: str = "") -> None:
        assert self.goal is not None
        self.goal.status, self.goal.reason = status, reason
        if status is GoalStatus.SUCCEEDED:
            self.stats.goals_succeeded += 1
        elif status is GoalStatus.FAILED:
            self.stats.goals_failed += 1
            key = reason.split(":")[0]
            self.stats.failures[key] = self.stats.failures.get(key, 0) + 1
        elif status is GoalStatus.CANCELLED:
            self.stats.goals_cancelled += 1
        self.path = None
        self._recovery = None
        self._aligning = False

    # --- the control loop -----------------------------------------------------------------------------------
    def held(self, now_s: float, pose: Pose2D) -> None:
        """The robot was held still on purpose (it gave way to a teammate): its progress is measured from now."""
        if self._progress_ref is not None:
            self._progress_ref = (now_s, pose)

    def update(self, now_s: float, pose: Pose2D, grid: OccupancyGrid, scan_xy: FloatArray | None) -> Twist:
        """The velocity command for this control period."""
        self._scan_xy = scan_xy
        g = self.goal
        if g is None or g.done:
            return self._out(0.0, 0.0)
        if self._within(pose, self.p.goal_tolerance_m) or self._aligning:
            # goal checker: position first, then (if asked) the heading, turning in place
            self._aligning = g.yaw_rad is not None
            if g.yaw_rad is not None:
                err = wrap_angle(g.yaw_rad - pose.theta)
                if abs(err) > self.p.yaw_tolerance_rad:
                    return self._out(0.0, max(-self.p.spin_speed_radps, min(self.p.spin_speed_radps, 2.0 * err)))
            self._aligning = False
            self._finish(GoalStatus.SUCCEEDED)
            return self._out(0.0, 0.0)
        if now_s - g.sent_s > self.p.goal_timeout_s:
            self._finish(GoalStatus.FAILED, f"timeout: not reached within {self.p.goal_timeout_s:.0f} s")
            return self._out(0.0, 0.0)
        if self._recovery is not None:
            return self._run_recovery(now_s, pose)
        due = self.path is None or now_s - self._last_check_s >= self.p.replan_period_s - 1e-9
        if due:
            self._refresh_costmap(now_s, grid, scan_xy)
            stale = now_s - self._last_plan_s >= self._path_age_limit_s() - 1e-9
            replan = stale or not self._path_holds(now_s, pose)
            if replan and not self._replan(now_s, pose, grid, scan_xy, refresh=False):
                return self._start_recovery(now_s, pose, "planning")
        assert self.path is not None and self.costmap is not None
        result = self._controller(pose, self._v, self._w, self.path.points_xy, self.costmap, scan_xy, self.p.dwa)
        if not result.valid:
            # replan with the current obstacles before giving up on this path
            if not self._replan(now_s, pose, grid, scan_xy):
                return self._start_recovery(now_s, pose, "planning")
            result = self._controller(pose, self._v, self._w, self.path.points_xy, self.costmap, scan_xy, self.p.dwa)
            if not result.valid:
                return self._start_recovery(now_s, pose, "blocked")
        # progress check
        assert self._progress_ref is not None
        t_ref, p_ref = self._progress_ref
        if pose.distance_to(p_ref) >= self.p.progress_m:
            self._progress_ref = (now_s, pose)
        elif now_s - t_ref > self.p.progress_window_s:
            # within the navigator's tolerance a stall reaches the goal; within a goal's own (looser) one only after
            # a recovery has tried to get nearer (it also turns the LiDAR and the camera: a new view)
            tolerance = self.p.stalled_goal_tolerance_m
            if g.stalled_tolerance_m is not None and g.recoveries >= 1:
                tolerance = max(tolerance, g.stalled_tolerance_m)
            if self._within(pose, tolerance):
                self._aligning = g.yaw_rad is not None  # then turn to the goal's heading, if it has one
                if not self._aligning:
                    self._finish(GoalStatus.SUCCEEDED, STALLED)
                return self._out(0.0, 0.0)
            self._close_stretch_ahead(now_s, pose)
            return self._start_recovery(now_s, pose, "no progress")
        return self._out(result.linear_mps, result.angular_radps)

    def _refresh_costmap(self, now_s: float, grid: OccupancyGrid, scan_xy: FloatArray | None) -> None:
        use_scan = None if self._clear_scan else scan_xy
        self._clear_scan = False
        self.costmap = self._costmaps.build(grid, use_scan, self.p.unknown_is_lethal)
        self._last_check_s = now_s

    def _path_age_limit_s(self) -> float:
        """How old the current path may grow before it is searched again (while it holds)."""
        if self.path is None:
            return 0.0
        limit = min(self.path.length_m * self.p.path_age_per_m_s, self.p.path_max_age_s)
        return max(self.p.replan_period_s, limit)

    def _path_holds(self, now_s: float, pose: Pose2D) -> bool:
        """Whether the current path may be driven on: the robot within ``path_deviation_m`` of it, and no point of
        it ahead (past the start's snapping distance, where a robot in an obstacle's inflation plans from) at or
        above the planner's cost limit or in a closed stretch."""
        if self.path is None or self.costmap is None:
            return False
        pts = self.path.points_xy
        d = np.hypot(pts[:, 0] - pose.x, pts[:, 1] - pose.y)
        k = int(np.argmin(d))
        if d[k] > self.p.path_deviation_m:
            return False
        ahead = pts[k:][d[k:] > _START_SNAP_M]
        if not len(ahead):
            return True
        now, inside, (i, j) = self._costs_along(ahead)
        if not inside.all():
            return False
        if np.any(now >= self.p.plan_max_cost):
            return False
        if self._path_costs is not None and len(self._path_costs) == len(pts):
            then = self._path_costs[k:][d[k:] > _START_SNAP_M]
            # the points are about a cell apart: the sums compare the stretch's costs as the planner counts them
            weight = self.p.cost_weight / MAX_NON_OBSTACLE
            rise = (weight * (now.sum(dtype=np.float64) - then.sum(dtype=np.float64))) / (
                len(then) + weight * then.sum(dtype=np.float64)
            )
            if rise > self.p.path_cost_rise:
                return False
        keep_out = self._keep_out_mask(now_s)
        return keep_out is None or not bool(keep_out[j, i].any())

    def _costs_along(
        self, pts: FloatArray
    ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.bool_], tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]]:
        """The costmap's cost at each point (0 outside the map), which points lie inside, and their cells (i, j)."""
        assert self.costmap is not None
        i, j = self.costmap.world_to_cell(pts[:, 0], pts[:, 1])
        h, w = self.costmap.shape
        inside = (i >= 0) & (i < w) & (j >= 0) & (j < h)
        costs = np.zeros(len(pts), dtype=np.uint8)
        costs[inside] = self.costmap.costs[j[inside], i[inside]]
        return costs, inside, (i, j)

    def _replan(
        self, now_s: float, pose: Pose2D, grid: OccupancyGrid, scan_xy: FloatArray | None, refresh: bool = True
    ) -> bool:
        assert self.goal is not None
        if refresh or self.costmap is None:
            self._refresh_costmap(now_s, grid, scan_xy)
        assert self.costmap is not None
        self._last_plan_s = now_s
        self.stats.plans += 1
        keep_out = self._keep_out_mask(now_s)
        # the closed stretches are advice: where they leave no way (the robot stalled in a passage both ways, or
        # the goal lies past the only one), the plan goes through them after all
        for mask in (keep_out, None) if keep_out is not None else (None,):
            try:
                self.path = plan(
                    self.costmap,
                    (pose.x, pose.y),
                    self.goal.goal_xy,
                    self.p.planner,
                    self.p.cost_weight,
                    self.p.goal_snap_m,
                    max_cost=self.p.plan_max_cost,
                    keep_out=mask,
                )
                if self.p.path_age_per_m_s > 0.0:  # only a kept path is checked against its planned costs
                    self._path_costs = self._costs_along(self.path.points_xy)[0]
                return True
            except PlanningError as exc:
                self.path = None
                self._plan_error = str(exc)
        return False

    def _close_stretch_ahead(self, now_s: float, pose: Pose2D) -> None:
        """Close the path's next ``stall_keep_out_m`` (from 0.15 m ahead of the robot, so that the robot's own
        cell stays open) to the planner for ``stall_keep_out_s``."""
        if self.path is None or self.p.stall_keep_out_m <= 0.0:
            return
        pts = self.path.points_xy
        k = int(np.argmin(np.hypot(pts[:, 0] - pose.x, pts[:, 1] - pose.y)))
        ahead = pts[k:]
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ahead, axis=0).T))])
        stretch = ahead[(along >= 0.15) & (along <= 0.15 + self.p.stall_keep_out_m)]
        if len(stretch):
            self._keep_out.append((now_s + self.p.stall_keep_out_s, stretch))
            self.stats.keep_outs += 1

    def _keep_out_mask(self, now_s: float) -> npt.NDArray[np.bool_] | None:
        """The cells of the stretches still closed (dilated by one cell: the path may not slip past diagonally)."""
        self._keep_out = [(t, pts) for t, pts in self._keep_out if t > now_s]
        if not self._keep_out or self.costmap is None:
            return None
        pts = np.concatenate([p for _, p in self._keep_out])
        i, j = self.costmap.world_to_cell(pts[:, 0], pts[:, 1])
        h, w = self.costmap.shape
        mask = np.zeros((h, w), dtype=bool)
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                jj, ii = j + dj, i + di
                ok = (jj >= 0) & (jj < h) & (ii >= 0) & (ii < w)
                mask[jj[ok], ii[ok]] = True
        return mask

    def _within(self, pose: Pose2D, tolerance_m: float) -> bool:
        """Whether the robot is within ``tolerance_m`` of the goal, or of the path's (snapped) goal."""
        assert self.goal is not None
        gx, gy = self.goal.goal_xy
        if math.hypot(gx - pose.x, gy - pose.y) <= tolerance_m:
            return True
        return self.path is not None and math.hypot(self.path.goal_xy[0] - pose.x, self.path.goal_xy[1] - pose.y) <= (
            tolerance_m
        )

    # --- recovery -------------------------------------------------------------------------------------------
    def _start_recovery(self, now_s: float, pose: Pose2D, why: str) -> Twist:
        assert self.goal is not None
        if self.goal.recoveries >= self.p.max_recoveries:
            detail = getattr(self, "_plan_error", "") if why == "planning" else ""
            self._finish(GoalStatus.FAILED, f"{why}: recoveries exhausted" + (f" ({detail})" if detail else ""))
            return self._out(0.0, 0.0)
        self.goal.recoveries += 1
        self.stats.recovery_events += 1
        self._clear_scan = True  # first behaviour: clear the costmap's scan obstacles at the next plan
        kind = ("spin", "backup", "spin", "wait")[self._recovery_step % 4]
        self._recovery_step += 1
        # a behaviour must not itself hit something: spin only where the swept footprint is clear, back up only
        # where the way back is, else drive the arc that gains the most clearance (pressed against an obstacle's
        # flank neither a spin nor a backup may be clear), else wait (for the map to change, or the next recovery)
        if kind == "spin" and not self._spin_is_clear(pose):
            kind = "backup"
        if kind == "backup" and not self._backup_is_clear(pose):
            kind = "spin" if self._spin_is_clear(pose) else "clear"
        twist = (0.0, 0.0)
        if kind == "clear":
            found = None if self.costmap is None else clearing_twist(pose, self.costmap, self._scan_xy, self.p.dwa)
            kind, twist = ("clear", found) if found is not None else ("wait", twist)
        p = self.p
        duration = {
            "spin": p.spin_rad / p.spin_speed_radps,
            "backup": p.backup_m / p.backup_speed_mps,
            "clear": p.dwa.horizon_s,
            "wait": p.wait_s,
        }[kind]
        direction = 1.0 if self._recovery_step % 2 else -1.0
        self._recovery = _Recovery(kind, now_s + duration, pose, direction, twist)
        self.path = None
        return self._run_recovery(now_s, pose)

    def _footprint_clear(self, centres_xy: FloatArray) -> bool:
        d = self.p.dwa
        if self.costmap is not None and np.any(self.costmap.cost_at(centres_xy[:, 0], centres_xy[:, 1]) >= 253):
            return False
        if self._scan_xy is not None and len(self._scan_xy):
            d2 = ((centres_xy[:, None, :] - self._scan_xy[None, :, :]) ** 2).sum(axis=2)
            if np.any(d2 < (d.footprint_radius_m + d.scan_clearance_m) ** 2):
                return False
        return True

    def _spin_is_clear(self, pose: Pose2D) -> bool:
        a = pose.theta + np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
        off = self.p.dwa.footprint_offset_m
        return self._footprint_clear(np.stack([pose.x + off * np.cos(a), pose.y + off * np.sin(a)], axis=1))

    def _backup_is_clear(self, pose: Pose2D) -> bool:
        s = -np.linspace(0.0, self.p.backup_m, 6) + self.p.dwa.footprint_offset_m
        return self._footprint_clear(
            np.stack([pose.x + s * math.cos(pose.theta), pose.y + s * math.sin(pose.theta)], axis=1)
        )

    def _run_recovery(self, now_s: float, pose: Pose2D) -> Twist:
        r = self._recovery
        assert r is not None
        if now_s >= r.until_s - 1e-9:
            self._recovery = None
            self._progress_ref = (now_s, pose)
            return self._out(0.0, 0.0)
        if r.kind == "spin":
            return self._out(0.0, r.direction * self.p.spin_speed_radps)
        if r.kind == "backup":
            return self._out(-self.p.backup_speed_mps, 0.0)
        if r.kind == "clear":
            return self._out(*r.twist)
        return self._out(0.0, 0.0)

    def _out(self, v: float, w: float) -> Twist:
        self._v, self._w = v, w
        return Twist(v, w)

    @property
    def recovering(self) -> bool:
        return self._recovery is not None
