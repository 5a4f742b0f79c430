"""The explorer node: picks frontier goals with a strategy, hands them to the navigator, and decides when
exploration is complete, and why (no frontiers, all blacklisted, time limit); optionally returns to start."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sarbot.core.grid import UNKNOWN, OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.explore.context import Context, Goal
from sarbot.explore.strategies import make_strategy
from sarbot.nav.costmap import Costmap


@dataclass(frozen=True, slots=True)
class ExplorerParams:
    strategy: str = "gain"
    period_s: float = 1.0  # how often a running goal is reconsidered
    empty_searches_to_stop: int = 3  # the reference stops after 3 consecutive searches without a cluster
    blacklist_s: float = 60.0
    reached_in_place_m: float = 0.1  # a goal reached within this of where it was sent is blacklisted
    sensor_range_m: float = 3.5
    # drop a running goal once this much of the area around it is known (strategies that reconsider a running goal)
    goal_known_fraction: float = 0.9
    return_to_start: bool = False
    plan_max_cost: int = 220  # as the navigator's planner, so that chosen goals are plannable
    strategy_options: dict[str, float | bool] = field(default_factory=dict)  # the strategy's own settings (by name)
    claim_weight: float = 0.9  # a team: how much of a goal's value a teammate's goal there takes (Context)
    nearer_weight: float = 1.0  # a team: what a goal nearer a teammate than the robot keeps of its value


@dataclass
class ExplorerState:
    goals: list[Goal] = field(default_factory=list)
    empty_searches: int = 0
    done_reason: str | None = None
    done_s: float | None = None  # sim time when exploration finished


class Explorer:
    def __init__(self, params: ExplorerParams, rng: np.random.Generator) -> None:
        self.p = params
        self.strategy = make_strategy(params.strategy, params.strategy_options)
        self.rng = rng
        self.blacklist: dict[tuple[float, float], float] = {}
        self.state = ExplorerState()
        self.current: Goal | None = None
        self._last_s = -math.inf
        self._sent_xy: tuple[float, float] | None = None  # where the robot stood when the current goal was sent
        self.returning = False
        self.claims: tuple[tuple[float, float], ...] = ()  # a team's other robots' goals, as last heard
        self.teammates: tuple[tuple[float, float], ...] = ()  # and where they stood
        self.partners: tuple[tuple[float, float], ...] = ()  # where those still exploring (with a goal) stood

    @property
    def done(self) -> bool:
        return self.state.done_reason is not None

    def goal_failed(self, now_s: float) -> None:
        """The navigator gave up on the current goal: blacklist it for a while."""
        if self.current is not None:
            self.blacklist[self.current.xy] = now_s + self.p.blacklist_s
        self.current = None

    def goal_reached(self, now_s: float = 0.0, stalled: bool = False, pose: Pose2D | None = None) -> None:
        """The navigator reached the current goal; ``stalled``: it stopped short, within the stalled-goal tolerance,
        as near as it could get, so the goal is blacklisted like a failed one (else the frontier it was for, still
        there, brings the robot back to the same stall). So is a goal reached where the robot stood when it was
        sent (``pose`` within ``reached_in_place_m``: the navigator snapped a goal in an obstacle's inflation to
        the reachable cell nearest the robot): it showed nothing new, and its frontier would choose it again at
        once (a 4 m room's mission re-sent one goal 939 times)."""
        in_place = (
            pose is not None
            and self._sent_xy is not None
            and math.hypot(pose.x - self._sent_xy[0], pose.y - self._sent_xy[1]) < self.p.reached_in_place_m
        )
        if (stalled or in_place) and self.current is not None:
            self.blacklist[self.current.xy] = now_s + self.p.blacklist_s
        self.current = None

    def due(self, now_s: float, idle: bool) -> bool:
        """Whether :meth:`step` would search now (so the caller builds the costmap only then)."""
        if self.done:
            return False
        if now_s - self._last_s < self.p.period_s - 1e-9 and (not idle or self.state.empty_searches > 0):
            return False  # one search per period (idle searches that found nothing wait for the next period)
        # the reference and the baselines finish each goal before choosing the next
        return idle or self.strategy.reconsiders

    def step(self, now_s: float, pose: Pose2D, grid: OccupancyGrid, costmap: Costmap, idle: bool) -> Goal | None:
        """A new goal to send, or None (keep going / finished: see :attr:`done`)."""
        if not self.due(now_s, idle):
            return None
        self._last_s = now_s
        dropped: Goal | None = None
        if not idle and self.current is not None and not self._still_useful(grid, self.current):
            dropped, self.current = self.current, None  # its frontier has been seen: choose again now
        ctx = Context(
            grid,
            costmap,
            pose,
            now_s,
            self.rng,
            self.p.sensor_range_m,
            self.blacklist,
            self.current,
            self.p.plan_max_cost,
            claims=self.claims,
            claim_weight=self.p.claim_weight,
            teammates=self.teammates,
            nearer_weight=self.p.nearer_weight,
            partners=self.partners,
        )
        goal = self.strategy.choose(ctx)
        if goal is not None and not (
            isinstance(goal, Goal) and len(goal.xy) == 2 and all(math.isfinite(float(v)) for v in goal.xy)
        ):
            kind = type(self.strategy)
            raise TypeError(
                f"strategy {kind.__module__}.{kind.__qualname__}.choose returned {goal!r}: "
                "a Goal with a finite (x, y) or None is expected"
            )
        if goal is None:
            if not idle:
                return None
            self.state.empty_searches += 1
            if self.state.empty_searches >= self.p.empty_searches_to_stop:
                bl = any(t > now_s for t in self.blacklist.values())
                self.state.done_reason = "all_blacklisted" if bl and self._frontiers_left(grid) else "no_frontiers"
                self.state.done_s = now_s
            return None
        self.state.empty_searches = 0
        kept = self.current if self.current is not None else dropped
        if kept is not None and not idle and goal.xy == kept.xy:
            # keep the running goal; also when it was just dropped as seen and the search chose it again (the
            # strategy's wider view still finds unknown space there): resending it would restart the navigator
            # every period, and the robot would never get there (hall seed 4 stood 650 s this way)
            self.current = replace(kept, route=goal.route)  # the same goal, the tour after it as planned now
            return None
        self.current = goal
        self._sent_xy = (pose.x, pose.y)
        self.state.goals.append(goal)
        return goal

    def _still_useful(self, grid: OccupancyGrid, goal: Goal) -> bool:
        r = max(1, round(self.p.sensor_range_m * 0.5 / grid.resolution_m))
        i, j = (int(v) for v in grid.world_to_cell(*goal.xy))
        window = grid.data[max(0, j - r) : j + r + 1, max(0, i - r) : i + r + 1]
        return bool(window.size) and float(np.mean(window == UNKNOWN)) > 1.0 - self.p.goal_known_fraction

    def _frontiers_left(self, grid: OccupancyGrid) -> bool:
        from sarbot.explore.frontier import find_frontiers

        return bool(find_frontiers(grid, 4))
