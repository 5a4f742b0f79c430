"""The mission (``sarbot run``): readiness-gated start-up, then a deterministic scheduler in sim time.

Start-up follows the reference's order (simulator, robot state, robot, SLAM, navigation, explorer) but gates each
stage on the previous one being ready instead of on fixed timers. Then, every control period (10 Hz): observe ->
SLAM on each new scan (5 Hz) -> refresh the map (2 Hz) -> explorer (1 Hz, or at once when the navigator is
idle) -> navigator (global plan 1 Hz, DWA every period) -> command -> advance the simulator. Everything runs in
one thread in sim time, so a seed fixes the whole mission.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.messages import Image, LaserScan, Odometry, PoseAnchor, Twist
from sarbot.core.plugins import load_plugins
from sarbot.core.robot import Observation, Robot
from sarbot.core.snapshot import MissionSnapshot
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.explore.explorer import Explorer
from sarbot.mission.camera_gate import CameraGate
from sarbot.mission.config import (
    MissionConfig,
    explorer_params,
    nav_params,
    perception_params,
    slam_config,
    speckle_params,
)
from sarbot.mission.inspect import CameraCoverage, Inspector
from sarbot.mission.metrics import CoverageMeter
from sarbot.nav.costmap import Costmap, CostmapUpdater
from sarbot.nav.navigator import STALLED, GoalStatus, Navigator
from sarbot.perception.node import DetectionEvent, FrameResult, PerceptionNode
from sarbot.sim.backend import MujocoRobot, TruthSource
from sarbot.slam.node import SlamNode
from sarbot.slam.scan_filter import speckle_filter
from sarbot.world.geometry import rasterize
from sarbot.world.scenario import Scenario

STAGES = ("simulator", "robot_state", "robot", "slam", "navigation", "explorer")


@dataclass
class MissionLog:
    """Everything a report needs, gathered while the mission runs."""

    coverage: list[tuple[float, float]] = field(default_factory=list)
    estimate: list[tuple[float, Pose2D]] = field(default_factory=list)
    truth: list[tuple[float, Pose2D]] = field(default_factory=list)
    startup: dict[str, dict[str, float]] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(
        default_factory=lambda: dict.fromkeys(("sim", "slam", "nav", "explore", "perception"), 0.0)
    )
    termination: str = "time_limit"
    wall_s: float = 0.0
    # termination "error": what raised (type, message, the plugin whose code raised it, the traceback)
    error: dict[str, Any] | None = None


def describe_error(exc: BaseException) -> dict[str, Any]:
    """What ended a mission: the exception's type and message, the plugin whose code raised it (None: sarbot's
    own code), and the traceback as text (written to the run folder as ``error.txt``)."""
    import traceback

    from sarbot.core.plugins import plugin_in_traceback

    return {
        "type": type(exc).__name__,
        "message": str(exc),
        "plugin": plugin_in_traceback(exc),
        "traceback": "".join(traceback.format_exception(exc)),
    }


class Mission:
    """Composes the stack on a robot (the scenario's simulated one unless ``robot`` is given: any backend of the
    Robot protocol); :meth:`run` executes the mission. The truth-based metrics (true trajectory, path length,
    SLAM error, collisions) need a backend that knows the truth (:class:`~sarbot.sim.backend.TruthSource`); the
    scenario's geometry gives coverage and hazard matching."""

    def __init__(
        self,
        scenario: Scenario,
        strategy: str,
        seed: int,
        config: MissionConfig | None = None,
        camera: bool = True,
        on_detection: Callable[[DetectionEvent], None] | None = None,
        robot: Robot | None = None,
        start: Pose2D | None = None,
        measure_coverage: bool = True,
    ) -> None:
        self.scenario, self.strategy, self.seed = scenario, strategy, seed
        self.cfg = config or MissionConfig()
        load_plugins(self.cfg.plugins)  # in a worker process too: what the config's strategy or planner needs
        self.rng = np.random.default_rng(seed)
        self.log = MissionLog()
        self._wall0 = time.perf_counter()
        # 1. simulator (its noise draws come from the same seeded generator family; drawn also when a robot is
        # given, so that every later draw is the same)
        sim_rng = np.random.default_rng(self.rng.integers(2**63))
        self.robot: Robot = robot if robot is not None else MujocoRobot(scenario, self.cfg.sim, sim_rng)
        self.owns_robot = robot is None  # the mission closes the simulator it made, not a caller's robot
        self.truth = self.robot if isinstance(self.robot, TruthSource) else None  # metrics only
        self._ready("simulator")
        # 2. robot state: the sensor mounting transforms (the robot_state_publisher's job)
        self.base_T_scan = pose2d_from_se3(self.robot.base_T_scan)
        self._ready("robot_state")
        self.start = start if start is not None else Pose2D(*scenario.robot.start)
        self.slam = SlamNode(slam_config(self.cfg), self.base_T_scan, self.start)
        self.nav = Navigator(nav_params(self.cfg))
        self.explorer = Explorer(explorer_params(self.cfg, strategy), np.random.default_rng(self.rng.integers(2**63)))
        # metrics only (a team measures its merged map instead)
        self.meter = CoverageMeter(rasterize(scenario), self.start) if measure_coverage else None
        self.perception = (
            PerceptionNode(perception_params(self.cfg), self.robot.base_T_camera, self.base_T_scan)
            if camera and self.cfg.perception.enabled
            else None
        )
        self.on_detection = on_detection
        pc = self.cfg.perception
        hfov = math.radians(self.cfg.sim.camera.hfov_deg)
        self.gate = CameraGate(hfov, pc.max_range_m, pc.gate_new_cells, pc.gate_max_gap_s) if pc.gate_frames else None
        self._executor = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="perception")
            if self.perception is not None and pc.async_detection
            else None
        )
        self._pending: Future[FrameResult] | None = None
        self._worker_cpu_s = 0.0
        self._costmap_cache: Costmap | None = None
        self._costmap_of: OccupancyGrid | None = None
        np_ = self.nav.p
        self._costmaps = CostmapUpdater(np_.inscribed_radius_m, np_.inflation_radius_m, np_.cost_scaling)
        self.inspector = Inspector(
            coverage=CameraCoverage(math.radians(self.cfg.sim.camera.hfov_deg)) if pc.visual_sweep else None,
            max_visits=pc.max_inspections if pc.inspect_partial or pc.visual_sweep else 0,
            fire_near_view_m=pc.fire_near_view_m,
        )
        self.grid: OccupancyGrid | None = None
        self.last_image: Image | None = None  # the latest camera frame and command, for recorders and viewers
        self.last_cmd = Twist()
        self.last_scan: tuple[LaserScan, Odometry] | None = None  # the scan SLAM processed last, with its odometry
        self._last_scan = -1.0
        self._scan_xy: np.ndarray | None = None
        self._speckle = speckle_params(self.cfg)
        self._filtered: LaserScan | None = None  # the latest sweep after the scan filter
        self._next_map = self._next_cov = self._next_cam = 0.0

    def _ready(self, stage: str) -> None:
        self.log.startup[stage] = {
            "sim_s": round(self.robot.time_s if hasattr(self, "robot") else 0.0, 3),
            "wall_s": round(time.perf_counter() - self._wall0, 3),
        }

    @property
    def ready(self) -> bool:
        return all(s in self.log.startup for s in STAGES)

    def _observe(self) -> Observation:
        """The robot's latest observation, its sweep through the scan filter (once per sweep) when one is set:
        what every part of the stack sees (laser_filters between the driver and its consumers)."""
        obs = self.robot.observe()
        if self._speckle is None or obs.scan is None:
            return obs
        if self._filtered is None or self._filtered.stamp_s != obs.scan.stamp_s:
            t0 = time.thread_time()
            self._filtered = speckle_filter(obs.scan, self._speckle)
            self.log.cpu_s["slam"] += time.thread_time() - t0
        return replace(obs, scan=self._filtered)

    # --- one control period ---------------------------------------------------------------------------------
    def _sense(self) -> None:
        obs = self._observe()
        if obs.scan is None or obs.scan_odometry is None:
            return
        if "robot" not in self.log.startup:
            self._ready("robot")  # 3. the robot publishes odometry and scans
        if obs.scan.stamp_s > self._last_scan:
            self._last_scan = obs.scan.stamp_s
            t0 = time.thread_time()
            self.slam.process(obs.scan, obs.scan_odometry)
            self.log.cpu_s["slam"] += time.thread_time() - t0
            self.last_scan = (obs.scan, obs.scan_odometry)
            self.log.estimate.append((obs.scan.stamp_s, self.slam.pose))
            if self.truth is not None:
                self.log.truth.append((obs.scan.stamp_s, self._true_pose()))
            if "slam" not in self.log.startup and self.slam.keyframes:
                self._ready("slam")  # 4. SLAM has a map frame and a first keyframe
        # current scan end points in the map frame, for the costmap and the local planner
        pose_now = self.pose(obs)
        self._scan_xy = pose_now.compose(self.base_T_scan).transform_points(obs.scan.points_xy())

    def _inspecting(self) -> bool:
        """Inspection still running or still to start (hazards seen only in part)."""
        if self.perception is None:
            return False
        return self.inspector.active or not self.inspector.finished

    def _camera_pose(self, pose: Pose2D) -> Pose2D:
        return pose.compose(Pose2D(float(self.robot.base_T_camera[0, 3]), float(self.robot.base_T_camera[1, 3]), 0.0))

    def _look(self) -> None:
        """One camera tick: apply the previous frame's results (at a fixed sim time, so a seed still fixes the
        mission), then, if the gate says the view is worth it, render and analyse a frame (on the worker thread
        when asynchronous: the detector runs while the simulator and SLAM go on)."""
        assert self.perception is not None
        t0 = time.thread_time()
        self._integrate_pending()
        obs = self._observe()
        pose = self.pose(obs)
        cam = self._camera_pose(pose)
        if self.gate is not None and not self.gate.should_look(
            self.robot.time_s, cam, self.grid, self.perception.tracker.tracks, force=self.inspector.holding
        ):
            self.log.cpu_s["perception"] += time.thread_time() - t0
            return
        image, depth = self.robot.capture()
        # a streamed frame (a ROS 2 camera) is older than the odometry: place it from the pose it was taken at,
        # through the backend's odometry at its stamp (a simulator renders now, so nothing changes there)
        odometry_at = getattr(self.robot, "odometry_at", None)
        if odometry_at is not None and abs(obs.odometry.stamp_s - image.stamp_s) > 1e-3:
            pose = pose.compose(obs.odometry.pose.between(odometry_at(image.stamp_s).pose))
        anchor = self.slam.anchor(pose)
        self.last_image = image
        if self.inspector.coverage is not None and self.grid is not None:  # what the camera has seen
            self.inspector.coverage.mark(cam, self.grid)
        if self._executor is not None:
            self._pending = self._executor.submit(self._analyse_timed, image, depth, pose, obs.scan, anchor)
        else:
            result = self.perception.analyse(image, depth, pose, obs.scan, anchor)
            self._emit_events(self.perception.integrate(result))
        self.log.cpu_s["perception"] += time.thread_time() - t0

    def _analyse_timed(
        self, image: Image, depth: Any, pose: Pose2D, scan: LaserScan | None, anchor: PoseAnchor | None
    ) -> FrameResult:
        """The worker's job; its CPU time (its own thread's) is added to perception when the result is applied."""
        assert self.perception is not None
        t0 = time.thread_time()
        result = self.perception.analyse(image, depth, pose, scan, anchor)
        self._worker_cpu_s = time.thread_time() - t0
        return result

    def _integrate_pending(self) -> None:
        if self._pending is None:
            return
        assert self.perception is not None
        result = self._pending.result()
        self._pending = None
        self.log.cpu_s["perception"] += self._worker_cpu_s
        self._emit_events(self.perception.integrate(result))

    def _reanchor(self) -> None:
        """Re-place the hazard views on the optimised keyframes (a loop closure corrects the poses they were
        taken from)."""
        if self.perception is None or not self.perception.tracker.tracks:
            return
        t0 = time.thread_time()
        self.perception.reanchor(self.slam.resolver())
        self.log.cpu_s["perception"] += time.thread_time() - t0

    def _emit_events(self, events: list[DetectionEvent]) -> None:
        if self.on_detection is not None:
            for e in events:
                self.on_detection(e)

    def collisions(self) -> int | None:
        """Collision events so far (metrics: from the backend's truth; None without one)."""
        return self.truth.ground_truth().collisions if self.truth is not None else None

    def snapshot(self) -> MissionSnapshot:
        """The mission now, as data for figures and viewers."""
        goal = self.nav.goal
        return MissionSnapshot(
            time_s=self.robot.time_s,
            grid=self.grid,
            pose=self.pose(),
            path=self.log.estimate,
            goal_xy=goal.goal_xy if goal is not None and not goal.done else None,
            hazards=tuple(self.perception.hazards()) if self.perception is not None else (),
            rgb=self.last_image.rgb if self.last_image is not None else None,
        )

    def pose(self, obs: Any | None = None) -> Pose2D:
        """Map-frame pose now: the SLAM pose at the last scan plus the odometry since."""
        obs = obs or self._observe()
        if obs.scan_odometry is None:
            return self.slam.pose
        return self.slam.pose.compose(obs.scan_odometry.pose.between(obs.odometry.pose))

    def run(self, max_time_s: float, on_tick: Callable[[Mission], None] | None = None) -> MissionLog:
        period = 1.0 / self.cfg.rates.control_hz
        try:
            while self.robot.time_s < max_time_s - 1e-9:
                cmd = self.step(self.robot.time_s)
                if cmd is None:
                    break
                self.robot.command(cmd)
                t0 = time.thread_time()
                self.robot.advance(period)
                self.log.cpu_s["sim"] += time.thread_time() - t0
                if on_tick is not None:
                    on_tick(self)
        except KeyboardInterrupt:
            self.log.termination = "interrupted"
        except (Exception, SystemExit) as exc:  # a failing plugin (or a bug, or a plugin's sys.exit) ends the
            # mission; the report says what happened
            self.log.termination = "error"
            self.log.error = describe_error(exc)
        self.finish()
        return self.log

    def step(self, now: float) -> Twist | None:
        """One control period up to its command: sense, refresh the map, sample coverage, look, decide. None when
        the mission is over (its termination is in the log); the caller commands the robot and advances time."""
        cfg = self.cfg
        self._sense()
        if now >= self._next_map - 1e-9 and "slam" in self.log.startup:
            t0 = time.thread_time()
            self.grid = self._map()
            self.log.cpu_s["slam"] += time.thread_time() - t0
            self._reanchor()
            self._next_map = now + cfg.rates.map_refresh_s
        if self.meter is not None and now >= self._next_cov - 1e-9 and self.grid is not None:
            self.log.coverage.append((round(now, 3), self.meter.measure(self.grid)))
            self._next_cov = now + cfg.rates.coverage_sample_s
        if self.perception is not None and now >= self._next_cam - 1e-9 and "slam" in self.log.startup:
            self._look()
            self._next_cam = now + 1.0 / cfg.perception.camera_hz
        cmd = self._decide(now)
        if self.explorer.done and (self.nav.goal is None or self.nav.goal.done) and not self._inspecting():
            self.log.termination = self.explorer.state.done_reason or "no_frontiers"
            return None
        self.last_cmd = cmd
        return cmd

    def _true_pose(self) -> Pose2D:
        """The backend's true pose in the SLAM map's frame (metrics only)."""
        assert self.truth is not None
        return self.truth.ground_truth().pose

    def _map(self) -> OccupancyGrid:
        """The map the stack works on: the SLAM's (a team's member merges its teammates' into it)."""
        return self.slam.map()

    def finish(self) -> None:
        """After the last period: the detector's pending frame, a stop command, the final map (rebuilt fresh),
        its coverage, the hazards re-placed on it, the CPU of the SLAM's second thread, the wall time."""
        try:
            if self.perception is not None:
                self._integrate_pending()
        finally:
            if self._executor is not None:
                self._executor.shutdown(wait=True)
                self._executor = None
        self.robot.command(
            self.nav.update(self.robot.time_s, self.pose(), self.grid, None) if self.grid is not None else _stop()
        )
        if self.grid is not None or self.slam.keyframes:
            self.slam.map(fresh=True)
            self.grid = self._map()
            if self.meter is not None:
                self.log.coverage.append((round(self.robot.time_s, 3), self.meter.measure(self.grid)))
            self._reanchor()
        self.log.cpu_s["slam"] += self.slam.thread_cpu_s  # map rebuilds on the second thread
        self.log.wall_s = time.perf_counter() - self._wall0

    def _costmap(self) -> Costmap:
        """The inflated costmap of the current map, updated once per map refresh where the map changed."""
        assert self.grid is not None
        if self._costmap_of is not self.grid:
            self._costmap_cache = self._costmaps.build(self.grid)
            self._costmap_of = self.grid
        assert self._costmap_cache is not None
        return self._costmap_cache

    def _decide(self, now: float) -> Twist:
        if self.grid is None:
            return Twist()
        pose = self.pose()
        if "navigation" not in self.log.startup:
            self._ready("navigation")  # 5. a costmap can be built from the first map
        t0 = time.thread_time()
        goal = self.nav.goal
        idle = goal is None or goal.done
        if goal is not None and goal.done and getattr(self, "_seen_goal", None) is not goal:
            self._seen_goal = goal
            if goal.status is GoalStatus.SUCCEEDED:
                self.explorer.goal_reached(now, stalled=goal.reason == STALLED, pose=pose)
            elif goal.status is GoalStatus.FAILED:
                self.explorer.goal_failed(now)
        new_goal = None
        if self.explorer.due(now, idle):
            new_goal = self.explorer.step(now, pose, self.grid, self._costmap(), idle)
        if "explorer" not in self.log.startup:
            self._ready("explorer")  # 6. the explorer has searched the first map
        if self.explorer.done and self.perception is not None and not self.explorer.returning:
            # 7. look again at hazards seen only in part, then finish
            cmd = self.inspector.step(now, pose, self.perception.tracker.tracks, self.grid, self._costmap, self.nav)
            self.log.cpu_s["explore"] += time.thread_time() - t0
            if cmd is not None:
                return cmd
            if self.inspector.active:
                return self.nav.update(now, pose, self.grid, self._scan_xy)
            t0 = time.thread_time()
        if self.explorer.done and self.explorer.p.return_to_start and not self.explorer.returning:
            self.explorer.returning = True
            self.explorer.state.done_reason = None
            self.nav.navigate_to((self.start.x, self.start.y), now, pose)
        elif self.explorer.returning and self.nav.goal is not None and self.nav.goal.done:
            self.explorer.state.done_reason = "returned_to_start"
        if new_goal is not None:
            self.nav.navigate_to(new_goal.xy, now, pose, stalled_tolerance_m=self.cfg.explore.goal_stalled_tolerance_m)
        self.log.cpu_s["explore"] += time.thread_time() - t0
        t0 = time.thread_time()
        cmd = self.nav.update(now, pose, self.grid, self._scan_xy)
        self.log.cpu_s["nav"] += time.thread_time() - t0
        return cmd


def _stop() -> Any:
    return Twist()


def startup_summary(log: MissionLog) -> dict[str, Any]:
    stages = {s: log.startup.get(s) for s in STAGES}
    done = [v["sim_s"] for v in stages.values() if v is not None]
    return {"order": list(STAGES), "stages": stages, "ready_sim_s": max(done) if done else math.nan}
