"""Running one mission end to end and writing its folder (the library side of ``sarbot run``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from sarbot.core.robot import Robot
from sarbot.mission.config import MissionConfig, dump
from sarbot.mission.metrics import match_hazards
from sarbot.mission.recording import BagSink, MissionTap, Sink
from sarbot.mission.report import write_outputs
from sarbot.mission.runner import Mission, startup_summary
from sarbot.perception.node import DetectionEvent
from sarbot.sim.backend import MujocoRobot
from sarbot.viz.maps import save_png
from sarbot.world.scenario import Scenario

if TYPE_CHECKING:
    from sarbot.viz.video import VideoSink


@dataclass(frozen=True, slots=True)
class Recording:
    """What to record beside the report: a ROS 2 bag folder, a live Foxglove server, a GIF video."""

    bag: Path | None = None
    live_port: int | None = None  # None: no live server
    live_host: str = "127.0.0.1"
    video: Path | None = None
    ros2_domain: int | None = None  # publish /map, /plan, /hazards, /tf map -> odom on this ROS 2 domain
    ros2: bool = False


class _Tap(Protocol):
    def __call__(self, mission: Mission, /) -> None: ...

    def finish(self, mission: Mission, /) -> None: ...

    def close(self, complete: bool = True, /) -> None: ...


class _VideoTap:
    """Feeds the GIF a snapshot of the mission when a frame is due (the video never sees the Mission)."""

    def __init__(self, sink: VideoSink) -> None:
        self.sink = sink

    def __call__(self, mission: Mission, /) -> None:
        if self.sink.due(mission.robot.time_s):
            self.sink.add(mission.snapshot())

    def finish(self, mission: Mission, /) -> None:
        snap = mission.snapshot()
        if snap.grid is not None:
            self.sink.frames.append(self.sink.frame(snap))  # the final map

    def close(self, complete: bool = True, /) -> None:
        self.sink.close()


def open_sinks(rec: Recording | None, topics: dict[str, str] | None = None) -> tuple[list[Sink], VideoSink | None]:
    """The recording's message sinks (bag, live view, ROS 2 output) and its video, opened (closed again if one
    of them fails to open); ``topics``: the bag's and the live view's (None: one robot's standard ones)."""
    if rec is None:
        return [], None
    sinks: list[Sink] = []
    video = None
    try:
        if rec.bag is not None:
            sinks.append(BagSink(rec.bag, topics))
        if rec.live_port is not None:
            from sarbot.io.live import LiveServer

            sinks.append(LiveServer(rec.live_host, rec.live_port, topics))
        if rec.ros2:
            from sarbot.io.ros2_robot import Ros2OutputSink

            sinks.append(Ros2OutputSink(rec.ros2_domain))
        if rec.video is not None:
            from sarbot.viz.video import VideoSink

            video = VideoSink(rec.video)
    except Exception:
        for s in sinks:
            s.close()
        raise
    return sinks, video


def _open_taps(rec: Recording | None) -> list[_Tap]:
    sinks, video = open_sinks(rec)
    taps: list[_Tap] = [MissionTap(sinks)] if sinks else []
    if video is not None:
        taps.append(_VideoTap(video))
    return taps


def navigation_figures(mission: Mission) -> dict[str, Any]:
    """The report's navigation figures of one robot (collisions: None without a backend that knows the truth)."""
    st = mission.nav.stats
    gt = mission.truth.ground_truth() if mission.truth is not None else None
    return {
        "goals_sent": st.goals_sent,
        "goals_succeeded": st.goals_succeeded,
        "goals_failed": st.goals_failed,
        "goals_cancelled": st.goals_cancelled,
        "recovery_events": st.recovery_events,
        "keep_outs": st.keep_outs,  # stretches of path closed to the planner after a stall
        "collisions": gt.collisions if gt is not None else None,
        "mean_goal_distance_m": round(st.mean_goal_distance_m, 3),
        # of the goals that ran to an end (a goal the explorer replaces by a better one is cancelled, not failed)
        "goal_success_rate": round(st.goals_succeeded / max(st.goals_succeeded + st.goals_failed, 1), 4),
        "failures": st.failures,
    }


def hazard_truth(scenario: Scenario) -> list[tuple[str, float, float]]:
    """The scenario's hazards as (kind, x, y) for matching."""
    return (
        [("fire", f.center[0], f.center[1]) for f in scenario.fires]
        + [("victim", v.center[0], v.center[1]) for v in scenario.victims]
        + [("smoke", sm.center[0], sm.center[1]) for sm in scenario.smoke]
    )


def run_mission(
    scenario: Scenario,
    strategy: str,
    seed: int,
    max_time_s: float,
    out_dir: Path,
    config: MissionConfig | None = None,
    camera: bool = True,
    on_tick: Callable[[Mission], None] | None = None,
    on_detection: Callable[[DetectionEvent], None] | None = None,
    recording: Recording | None = None,
    robot: Robot | None = None,
) -> dict[str, Any]:
    """One mission on the scenario's simulated robot, or on ``robot`` (any Robot backend: without ground truth
    the report's truth-based figures, path length, SLAM error and collisions, are None)."""
    mission = Mission(scenario, strategy, seed, config, camera, on_detection, robot)
    out_dir.mkdir(parents=True, exist_ok=True)
    if camera:
        save_png(out_dir / "camera_start.png", mission.robot.capture()[0].rgb)
    taps = _open_taps(recording)
    hooks = [h for h in (*taps, on_tick) if h is not None]

    def tick(m: Mission) -> None:
        for h in hooks:
            h(m)

    complete = False
    try:
        log = mission.run(max_time_s, tick)
        for t in taps:
            t.finish(mission)  # the final state: the last scan, the final map and hazards
        complete = log.termination != "error"
    finally:
        for t in taps:
            t.close(complete)  # a crashed mission's bag is kept as <bag>.partial
    robot = mission.robot
    if camera:
        save_png(out_dir / "camera_end.png", robot.capture()[0].rgb)
        if isinstance(robot, MujocoRobot):
            save_png(out_dir / "topdown.png", robot.render_topdown())
    navigation = navigation_figures(mission)
    perception = mission.perception
    hazards = perception.hazards() if perception is not None else []
    errors, summary, false_reports = match_hazards([(h.kind, h.x_m, h.y_m) for h in hazards], hazard_truth(scenario))
    recording_info = {}
    if recording is not None and recording.bag is not None:
        bag = recording.bag if complete else recording.bag.with_name(recording.bag.name + ".partial")
        recording_info = {"recording": {"bag": bag.name, "complete": complete}}
    error_info: dict[str, Any] = {}
    if log.error is not None:
        from sarbot.core.atomic import atomic_write_text

        atomic_write_text(out_dir / "error.txt", log.error["traceback"])
        error_info = {"error": {k: v for k, v in log.error.items() if k != "traceback"} | {"details": "error.txt"}}
    extra = {
        **recording_info,
        **error_info,
        "hazards": [
            {
                "kind": h.kind,
                "x": round(h.x_m, 4),
                "y": round(h.y_m, 4),
                "views": h.views,
                "error_m": None if e is None else round(e, 4),
            }
            for h, e in zip(hazards, errors, strict=True)
        ],
        "hazard_summary": summary | {"false_reports": false_reports},
        "perception": {
            "enabled": perception is not None,
            "frames": perception.frames if perception is not None else 0,
            "detections": perception.detections if perception is not None else {},
            "frames_skipped": mission.gate.skips if mission.gate is not None else 0,
            "fire_detector": mission.cfg.perception.fire_detector,
        },
        "startup": startup_summary(log),
        "exploration": {
            "goals": len(mission.explorer.state.goals),
            "blacklisted": len(mission.explorer.blacklist),
            # the exploration's end (sim s); the inspection of partly seen hazards and the visual sweep follow
            "done_s": None if mission.explorer.state.done_s is None else round(mission.explorer.state.done_s, 3),
            "inspections": mission.inspector.inspected,
        },
    }
    grid = mission.grid if mission.grid is not None else mission.slam.map(fresh=True)
    report = write_outputs(
        out_dir,
        scenario,
        strategy,
        seed,
        {"mission": dump(mission.cfg)},
        grid,
        mission.slam,
        log.estimate,
        log.truth,
        log.coverage,
        log.termination,
        robot.time_s,
        log.wall_s,
        log.cpu_s,
        navigation,
        extra,
    )
    if mission.owns_robot and isinstance(robot, MujocoRobot):
        robot.close()
    return report
