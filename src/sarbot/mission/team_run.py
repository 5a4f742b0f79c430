"""Running a team's mission end to end and writing its folder (``sarbot run --robots N``).

The folder holds what a single robot's does (DESIGN.md section 3: report.json with every contract key, the map,
trajectory.tum and groundtruth.tum of robot 0, coverage.csv), figures for the team: the map is the merge of every
robot's map, map.png draws every robot's path, coverage and times are the team's, hazards are fused across the
robots; beside them ``robots`` in report.json (each robot's path, goals, SLAM error, collisions) and ``team`` (the
starts, the radio and its messages), and ``trajectory_robot_K.tum`` / ``groundtruth_robot_K.tum`` per robot.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sarbot.core.atomic import atomic_write_json, atomic_write_text
from sarbot.core.grid import write_map
from sarbot.core.trajectory import path_length_m, write_tum
from sarbot.io import rosmsg
from sarbot.io.bag import team_topics
from sarbot.mission.config import MissionConfig, dump
from sarbot.mission.metrics import match_hazards, time_to
from sarbot.mission.output import empty_report, peak_rss_mb
from sarbot.mission.recording import MissionTap
from sarbot.mission.report import slam_figures
from sarbot.mission.run import Recording, hazard_truth, navigation_figures, open_sinks
from sarbot.mission.team import TeamMember, TeamMission, fuse_hazards
from sarbot.perception.node import DetectionEvent
from sarbot.viz.maps import TEAM_RGB, draw_markers, draw_path, draw_robot, grid_image, save_png
from sarbot.world.scenario import Scenario, scenario_yaml

COLOURS = TEAM_RGB  # one colour per robot on map.png and in the video


class TeamTaps:
    """A team's recording: each robot's state under its namespace (``/robot_K/...``, MissionTap; frames
    ``robot_K/...`` on the shared /tf), the team's map on ``/map``, into the same sinks (one bag, one live view),
    and the video of the merged map with every robot."""

    def __init__(self, recording: Recording | None, robots: int, map_period_s: float = 2.0) -> None:
        if recording is not None and recording.ros2:
            raise ValueError("a team's recording goes to a bag, a live view or a video, not to ROS 2")
        self.sinks, self.video = open_sinks(recording, team_topics(robots))
        self.taps = [MissionTap(self.sinks, map_period_s, ns=f"robot_{k}") for k in range(robots)] if self.sinks else []
        self.map_period_s = map_period_s
        self._next_map = 0.0

    def __call__(self, team: TeamMission) -> None:
        for tap, m in zip(self.taps, team.members, strict=False):  # no taps without sinks
            tap(m)
        t = team.time_s
        if self.sinks and team.grid is not None and t >= self._next_map - 1e-9:
            self._next_map = t + self.map_period_s
            for s in self.sinks:
                s.emit("/map", t, rosmsg.occupancy_grid_msg(t, team.grid))
        if self.video is not None and self.video.due(t):
            self.video.add(team.snapshot())

    def finish(self, team: TeamMission) -> None:
        for tap, m in zip(self.taps, team.members, strict=False):
            tap.finish(m)
        self._next_map = 0.0
        self(team)
        if self.video is not None:
            snap = team.snapshot()
            if snap.grid is not None:
                self.video.frames.append(self.video.frame(snap))

    def close(self, complete: bool = True) -> None:
        for s in self.sinks:
            s.close(complete)
        if self.video is not None:
            self.video.close()


def team_size(config: MissionConfig, scenario: Scenario, robots: int | None = None) -> int:
    """How many robots a mission runs: ``robots`` (``sarbot run --robots``), else the config's ``team.robots``,
    else as many as the scenario's ``robots`` list names, else 1."""
    if robots is not None:
        return robots
    if config.team.robots is not None:
        return config.team.robots
    return max(1, len(scenario.robots))


def run_team_mission(
    scenario: Scenario,
    strategy: str,
    seed: int,
    robots: int,
    max_time_s: float,
    out_dir: Path,
    config: MissionConfig | None = None,
    camera: bool = True,
    on_tick: Callable[[TeamMission], None] | None = None,
    on_detection: Callable[[DetectionEvent], None] | None = None,
    recording: Recording | None = None,
) -> dict[str, Any]:
    """A team's mission and its folder; ``recording``: a bag (one for the team, each robot's topics under
    ``/robot_K``), a live view, the video."""
    team = TeamMission(scenario, strategy, seed, robots, config, camera, on_detection)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        taps = TeamTaps(recording, robots)
        complete = False
        try:

            def tick(tm: TeamMission) -> None:
                taps(tm)
                if on_tick is not None:
                    on_tick(tm)

            team.run(max_time_s, tick)
            taps.finish(team)
            complete = team.log.termination != "error"
        finally:
            taps.close(complete)
        if camera:
            save_png(out_dir / "topdown.png", team.sim.render_topdown())
        report = write_team_outputs(out_dir, team)
        if recording is not None and recording.bag is not None:
            bag = recording.bag if complete else recording.bag.with_name(recording.bag.name + ".partial")
            report["recording"] = {"bag": bag.name, "complete": complete}
            atomic_write_json(out_dir / "report.json", report)
        return report
    finally:
        team.close()


def team_keyframe_errors(team: TeamMission, m: TeamMember) -> np.ndarray:
    """Robot ``m``'s keyframe errors (m) in the team's frame (its frame as the team found it, against the truth
    in the building); none while its frame is unknown."""
    frame = team.team_frame(m.index)
    if frame is None or not m.log.truth:
        return np.zeros(0)
    stamp_truth = {t: m.truth_origin.compose(p) for t, p in m.log.truth}
    pairs = [
        (frame.compose(p), stamp_truth[k.stamp_s])
        for p, k in zip(m.slam.keyframe_poses(), m.slam.keyframes, strict=True)
        if k.stamp_s in stamp_truth
    ]
    return np.array([math.hypot(a.x - b.x, a.y - b.y) for a, b in pairs], dtype=np.float64)


def _robot_figures(m: TeamMember) -> dict[str, Any]:
    gt = m.truth.ground_truth() if m.truth is not None else None
    hazards = m.perception.hazards() if m.perception is not None else []
    return {
        "index": m.index,
        "start": [round(m.start.x, 4), round(m.start.y, 4), round(m.start.theta, 4)],
        "termination": m.log.termination,
        "done_s": None if m.explorer.state.done_s is None else round(m.explorer.state.done_s, 3),
        "path_length_m": round(path_length_m([p for _, p in m.log.truth]), 3) if m.log.truth else None,
        "slam": slam_figures(m.slam, m.log.estimate, m.log.truth),
        "navigation": navigation_figures(m),
        "robot_collisions": gt.robot_collisions if gt is not None else None,
        "gave_way": m.yields,
        "goals": len(m.explorer.state.goals),
        "hazards_seen": len(hazards),
        "cpu_s": {k: round(v, 3) for k, v in m.log.cpu_s.items()},
    }


def _frame_error(team: TeamMission, m: TeamMember) -> dict[str, float] | None:
    """How far the found frame of robot ``m``'s map lies from the truth (metrics only; None: not found)."""
    frame = team.team_frame(m.index)
    if frame is None:
        return None
    t = m.truth_origin
    return {
        "m": round(math.hypot(frame.x - t.x, frame.y - t.y), 4),
        "deg": round(math.degrees(abs(math.remainder(frame.theta - t.theta, 2 * math.pi))), 3),
    }


def write_team_outputs(out_dir: Path, team: TeamMission) -> dict[str, Any]:
    """Every file of the folder (atomically) and the report."""
    scenario, log, members = team.scenario, team.log, team.members
    grid = team.grid if team.grid is not None else members[0].slam.map(fresh=True)
    write_map(grid, out_dir / "map.pgm")
    for m in members:
        est, truth = m.log.estimate, m.log.truth
        write_tum(out_dir / f"trajectory_robot_{m.index}.tum", [t for t, _ in est], [p for _, p in est])
        if truth:
            write_tum(out_dir / f"groundtruth_robot_{m.index}.tum", [t for t, _ in truth], [p for _, p in truth])
    first = members[0].log
    write_tum(out_dir / "trajectory.tum", [t for t, _ in first.estimate], [p for _, p in first.estimate])
    if first.truth:
        write_tum(out_dir / "groundtruth.tum", [t for t, _ in first.truth], [p for _, p in first.truth])
    coverage = log.coverage
    atomic_write_text(
        out_dir / "coverage.csv", "time_s,coverage\n" + "".join(f"{t:.1f},{c:.5f}\n" for t, c in coverage)
    )
    reports = [
        (m.index, h.kind, h.x_m, h.y_m, h.views)
        for m in members
        if m.perception is not None
        for h in m.perception.hazards()
    ]
    fused = fuse_hazards(reports, team.cfg.team.fuse_radius_m)
    errors, summary, false_reports = match_hazards([(k, x, y) for k, x, y, _, _ in fused], hazard_truth(scenario))

    img = grid_image(grid, scale=2)
    for m in members:
        colour = COLOURS[m.index % len(COLOURS)]
        draw_path(img, grid, 2, [(p.x, p.y) for _, p in m.log.truth], colour)
        draw_path(img, grid, 2, [(p.x, p.y) for _, p in m.log.estimate], (200, 40, 40), thickness=1)
        if m.log.truth:
            last = m.log.truth[-1][1]
            draw_robot(img, grid, 2, last.x, last.y, last.theta, colour)
    draw_markers(img, grid, 2, [f.center for f in scenario.fires], (255, 100, 0))
    draw_markers(img, grid, 2, [v.center for v in scenario.victims], (40, 60, 255))
    draw_markers(img, grid, 2, [(x, y) for _, x, y, _, _ in fused], (255, 0, 255), 4, [k[0].upper() for k, *_ in fused])
    save_png(out_dir / "map.png", img)
    atomic_write_text(out_dir / "scenario.yaml", scenario_yaml(scenario))
    atomic_write_text(out_dir / "config.yaml", yaml.safe_dump({"mission": dump(team.cfg)}, sort_keys=False))

    per_robot = [_robot_figures(m) for m in members]
    kf = np.concatenate([team_keyframe_errors(team, m) for m in members])
    cpu = {k: round(sum(m.log.cpu_s[k] for m in members), 3) for k in members[0].log.cpu_s}
    cpu["sim"] = round(log.sim_cpu_s, 3)
    navs = [r["navigation"] for r in per_robot]

    def total(key: str) -> Any:
        values = [n[key] for n in navs]
        return None if any(v is None for v in values) else sum(values)

    paths = [r["path_length_m"] for r in per_robot]
    report = empty_report(scenario.name, team.strategy, team.seed)
    report |= {
        "sim_time_s": round(team.time_s, 3),
        "wall_time_s": round(log.wall_s, 3),
        "coverage": round(coverage[-1][1], 5) if coverage else 0.0,
        "time_to_75_s": time_to(coverage, 0.75),
        "time_to_90_s": time_to(coverage, 0.90),
        "time_to_99_s": time_to(coverage, 0.99),
        "path_length_m": None if any(p is None for p in paths) else round(sum(paths), 3),
        "termination": log.termination,
    }
    report["slam"] = {
        # every robot's keyframes in the building's frame: the merged map's error
        "ate_mean_m": round(float(kf.mean()), 4) if len(kf) else None,
        "ate_max_m": round(float(kf.max()), 4) if len(kf) else None,
        "loop_closures": sum(m.slam.loop_closures for m in members),
        "keyframes": len(kf),
    }
    report["navigation"] = {
        "goals_sent": total("goals_sent"),
        "goals_succeeded": total("goals_succeeded"),
        "goals_failed": total("goals_failed"),
        "recovery_events": total("recovery_events"),
        "collisions": total("collisions"),  # each robot's own count: a touch of two teammates counts twice
        "robot_collisions": None
        if any(r["robot_collisions"] is None for r in per_robot)
        else sum(r["robot_collisions"] for r in per_robot),
    }
    report["hazards"] = [
        {
            "kind": k,
            "x": round(x, 4),
            "y": round(y, 4),
            "views": n,
            "error_m": None if e is None else round(e, 4),
            "robots": list(rs),
        }
        for (k, x, y, n, rs), e in zip(fused, errors, strict=True)
    ]
    report["hazard_summary"] = summary | {"false_reports": false_reports}
    report["resources"] = {"peak_rss_mb": round(peak_rss_mb(), 1), "cpu_s": cpu}
    c = team.cfg.team.comms
    st = team.channel.stats
    report["team"] = {
        "robots": len(members),
        "map_merge": "known start poses" if team.cfg.team.known_starts else "frames found by matching maps",
        "frames_found": [team.team_frame(m.index) is not None for m in members],
        "frame_errors": [_frame_error(team, m) for m in members],
        "frames_found_s": [0.0 if m.index == 0 else members[0].frames.found_s.get(m.index) for m in members]
        if not team.cfg.team.known_starts
        else None,
        "alignment_attempts": members[0].frames.attempts,
        "frames_refuted": members[0].frames.refuted,
        "comms": {
            "range_m": c.range_m,
            "latency_s": c.latency_s,
            "drop_prob": c.drop_prob,
            "period_s": c.period_s,
            "sent": st.sent,
            "delivered": st.delivered,
            "dropped": st.dropped,
            "out_of_range": st.out_of_range,
        },
    }
    report["robots"] = per_robot
    if log.error is not None:
        atomic_write_text(out_dir / "error.txt", log.error["traceback"])
        report["error"] = {k: v for k, v in log.error.items() if k != "traceback"} | {"details": "error.txt"}
    atomic_write_json(out_dir / "report.json", report)
    return report
