"""Mission commands: ``run`` (one mission; DESIGN.md section 3), ``reproduce`` (the reference's experiments) and
``config`` (every tunable as YAML)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from sarbot.cli.common import (
    INTERRUPTED_EXIT,
    ScenarioOpt,
    console,
    err_console,
    fail,
    graceful_interrupts,
    output_folder,
)
from sarbot.cli.console import DETECTION_MODES, HazardLog, end_of_mission, mission_table
from sarbot.world.scenario import ScenarioError, load_scenario


def run(
    scenario: ScenarioOpt = "warehouse",
    strategy: Annotated[
        str, typer.Option(help="exploration: gain, tour (sarbot), largest (reference), nearest, random, scripted")
    ] = "gain",
    seed: Annotated[int, typer.Option(min=0, max=2**63 - 1, help="seed of every random draw")] = 1,
    max_time: Annotated[float, typer.Option("--max-time", help="sim-time limit (s)")] = 900.0,
    robots: Annotated[
        int | None,
        typer.Option(
            "--robots",
            min=1,
            max=16,
            help="a team of N robots (default: the config's team.robots, else as many as the scenario's robots "
            "list names, else 1)",
        ),
    ] = None,
    out: Annotated[Path | None, typer.Option(help="output folder (default runs/<timestamp>/)")] = None,
    config: Annotated[
        Path | None, typer.Option(help="YAML overriding any part of the defaults (sarbot config)")
    ] = None,
    no_camera: Annotated[bool, typer.Option("--no-camera", help="skip camera frames")] = False,
    robot: Annotated[str, typer.Option(help="sim (the MuJoCo simulator) or ros2 (a ROS 2 robot over DDS)")] = "sim",
    ros_domain: Annotated[int | None, typer.Option("--ros-domain", min=0, max=232, help="ROS_DOMAIN_ID")] = None,
    twist_stamped: Annotated[
        bool, typer.Option("--twist-stamped", help="send /cmd_vel as TwistStamped (Jazzy's Nav2 convention)")
    ] = False,
    compressed: Annotated[
        bool, typer.Option("--compressed", help="ROS 2: the camera's colour from /camera/image_raw/compressed")
    ] = False,
    sim_time: Annotated[
        bool,
        typer.Option(
            "--sim-time/--no-sim-time", help="ROS 2: time from /clock (a simulator) or from the stamps (a robot)"
        ),
    ] = True,
    ros_timeout: Annotated[
        float, typer.Option("--ros-timeout", min=0.1, max=600, help="seconds to wait for the robot's topics")
    ] = 10.0,
    record: Annotated[bool, typer.Option("--record", help="also record a ROS 2 bag (MCAP) into OUT/bag")] = False,
    live: Annotated[bool, typer.Option("--live", help="serve a live Foxglove view (ws://127.0.0.1:PORT)")] = False,
    live_port: Annotated[int, typer.Option("--live-port", min=0, max=65535, help="port of the live view")] = 8765,
    video: Annotated[bool, typer.Option("--video", help="also write OUT/mission.gif")] = False,
    detections: Annotated[
        str,
        typer.Option(
            help="what to print while running: hazards (a line per new or moved hazard), paper (the reference's "
            "DETECTION SUMMARY block per detection), none"
        ),
    ] = "hazards",
    quiet: Annotated[bool, typer.Option("--quiet", help="print no detection lines (--detections none)")] = False,
    plugin: Annotated[
        list[str] | None,
        typer.Option("--plugin", help="a plugin (Python file or module) registering strategies etc.; repeatable"),
    ] = None,
) -> None:
    """Run one mission in the simulator (explore, map, report) and write its output folder."""
    from sarbot.core.plugins import PluginError
    from sarbot.explore.strategies import strategy_names
    from sarbot.io.bag import BagError
    from sarbot.mission.config import (
        ConfigError,
        check_strategy_options,
        load_config,
        load_plugin_specs,
        with_plugins,
    )
    from sarbot.mission.output import default_run_dir
    from sarbot.perception.yolo import ModelError
    from sarbot.sim.camera import RenderError

    if robot not in ("sim", "ros2"):
        fail(f"--robot {robot!r}: choose sim or ros2")
    if robot == "ros2" and strategy == "scripted":
        fail("--robot ros2 needs an autonomous strategy (not scripted)")
    if detections not in DETECTION_MODES:
        fail(f"--detections {detections!r}: choose one of {', '.join(DETECTION_MODES)}")
    mode = "none" if quiet else detections
    if strategy == "scripted" and (record or live or video):
        fail("--record, --live and --video need an autonomous strategy (not scripted)")
    if not (max_time > 0 and math.isfinite(max_time)):
        fail("--max-time must be a positive number of seconds")
    try:
        scn = load_scenario(scenario)
        specs = load_plugin_specs(plugin or [])  # first: the config may name what they register
        cfg = with_plugins(load_config(config), specs)
    except (ScenarioError, ConfigError) as exc:
        fail(str(exc))
    except PluginError as exc:
        fail(f"--plugin: {exc}")
    # the strategies known now: the built-in ones and those the plugins registered
    if strategy not in [*strategy_names(), "scripted"]:
        fail(f"--strategy {strategy!r}: choose one of {', '.join([*strategy_names(), 'scripted'])}")
    if strategy != "scripted":
        try:
            check_strategy_options(cfg, strategy)
        except ConfigError as exc:
            fail(f"{config}: {exc}" if config else str(exc))
    from sarbot.mission.team_run import team_size as size_of_team

    team_size = size_of_team(cfg, scn, robots)
    if team_size > 1:
        if robot != "sim" or strategy == "scripted":
            fail("--robots: a team runs in the simulator with an autonomous strategy (not --robot ros2, not scripted)")
        from sarbot.world.placement import team_starts

        try:
            team_starts(scn, team_size)
        except ScenarioError as exc:
            fail(f"--robots {team_size}: {exc}")
    out_dir = output_folder(out or default_run_dir())
    team_note = f" robots={team_size}" if team_size > 1 else ""
    console.print(f"[bold]sarbot run[/] scenario={scn.name} strategy={strategy} seed={seed}{team_note} -> {out_dir}")
    with (
        graceful_interrupts(),
        Progress(
            TextColumn("[progress.description]{task.description}"),
            BarColumn(),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
            console=console,
            transient=False,
        ) as progress,
    ):
        task = progress.add_task("sim time", total=max_time, info="")
        try:
            if strategy == "scripted":
                from sarbot.runners.scripted_run import run_scripted

                def on_scripted(t: float, info: dict[str, Any]) -> None:
                    progress.update(
                        task,
                        completed=t,
                        info=f"t={t:6.1f} s  waypoint {info['waypoint']}/"
                        f"{info['waypoints']}  coverage {100 * info['coverage']:5.1f} %",
                    )

                report = run_scripted(scn, seed, max_time, out_dir, cfg.sim, cfg.slam, not no_camera, on_scripted)
            elif team_size > 1:
                from sarbot.mission.team import TeamMission
                from sarbot.mission.team_run import run_team_mission

                def on_team_tick(tm: TeamMission) -> None:
                    t = tm.time_s
                    if int(t * 10) % 10:
                        return
                    cov = tm.log.coverage[-1][1] if tm.log.coverage else 0.0
                    done = sum(m.finished for m in tm.members)
                    hits = sum(m.collisions() or 0 for m in tm.members)
                    progress.update(
                        task,
                        completed=t,
                        info=f"t={t:6.1f} s  coverage {100 * cov:5.1f} %  robots done {done}/{len(tm.members)}  "
                        f"collisions {hits}",
                    )

                from sarbot.mission.run import Recording

                if live:
                    progress.console.print(f"live view: open Foxglove on ws://127.0.0.1:{live_port}")
                report = run_team_mission(
                    scn,
                    strategy,
                    seed,
                    team_size,
                    max_time,
                    out_dir,
                    cfg,
                    not no_camera,
                    on_team_tick,
                    recording=Recording(
                        bag=out_dir / "bag" if record else None,
                        live_port=live_port if live else None,
                        video=out_dir / "mission.gif" if video else None,
                    ),
                )
            else:
                from sarbot.mission.run import run_mission
                from sarbot.mission.runner import Mission

                hazard_log = HazardLog()

                def on_tick(m: Mission) -> None:
                    t = m.robot.time_s
                    if int(t * 10) % 10:
                        return
                    cov = m.log.coverage[-1][1] if m.log.coverage else 0.0
                    hz = m.perception.hazards() if m.perception is not None else []
                    if mode == "hazards":
                        for line in hazard_log.update(t, hz):
                            progress.console.print(line, highlight=False, soft_wrap=True)
                    found = "  ".join(f"{k} {sum(h.kind == k for h in hz)}" for k in ("fire", "smoke", "victim"))
                    progress.update(
                        task,
                        completed=t,
                        info=f"t={t:6.1f} s  coverage {100 * cov:5.1f} %  hazards: {found}  "
                        f"goals {m.nav.stats.goals_sent}  collisions {m.collisions()}",
                    )

                from sarbot.perception.node import DetectionEvent, summary_lines

                def on_detection(e: DetectionEvent) -> None:
                    if mode == "paper":
                        progress.console.print("\n".join(summary_lines(e)), highlight=False, soft_wrap=True)

                from sarbot.mission.run import Recording

                rec = Recording(
                    bag=out_dir / "bag" if record else None,
                    live_port=live_port if live else None,
                    video=out_dir / "mission.gif" if video else None,
                )
                if live:
                    progress.console.print(f"live view: open Foxglove on ws://127.0.0.1:{live_port}")
                backend = None
                if robot == "ros2":
                    from sarbot.io.dds import DdsUnavailableError
                    from sarbot.io.ros2_robot import Ros2Options, Ros2Robot, Ros2TopicError

                    try:
                        backend = Ros2Robot(
                            Ros2Options(
                                domain=ros_domain,
                                use_sim_time=sim_time,
                                twist_stamped=twist_stamped,
                                camera=not no_camera,
                                compressed=compressed,
                                timeout_s=ros_timeout,
                            )
                        )
                    except (Ros2TopicError, DdsUnavailableError) as exc:
                        fail(f"--robot ros2: {exc}")
                    rec = Recording(rec.bag, rec.live_port, rec.live_host, rec.video, ros_domain, True)
                try:
                    report = run_mission(
                        scn, strategy, seed, max_time, out_dir, cfg, not no_camera, on_tick, on_detection, rec, backend
                    )
                finally:
                    if backend is not None:
                        backend.stop()  # a zero /cmd_vel, whatever ended the mission
        except RenderError as exc:
            fail(str(exc))
        except (BagError, ModelError, OSError) as exc:
            fail(str(exc))
        except KeyboardInterrupt:  # before the mission's loop ran, or after it: nothing to report
            err_console.print(f"interrupted: no report written ({out_dir})", highlight=False, soft_wrap=True)
            raise typer.Exit(INTERRUPTED_EXIT) from None
        progress.update(task, completed=max_time)
    console.print(mission_table(report, f"mission {scn.name} ({strategy}, seed {seed})"))
    console.print(f"report: {out_dir / 'report.json'}")
    end_of_mission(report, out_dir)


def reproduce(
    seeds: Annotated[int, typer.Option(help="seeds per strategy")] = 3,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/reproduce"),
    max_time: Annotated[float, typer.Option("--max-time", help="sim-time limit per mission (s)")] = 600.0,
    jobs: Annotated[int, typer.Option(min=1, help="missions run at once (worker processes)")] = 1,
    keep_missions: Annotated[
        bool, typer.Option("--keep-missions/--no-keep-missions", help="keep each mission's run folder in OUT/missions")
    ] = True,
) -> None:
    """The reference's experiments: strategies x seeds, localization vs views, detection vs angle; table + figures.
    The reference's stack runs as its paper describes it (paper mode) beside sarbot's (docs/reproduce.md)."""
    from sarbot.runners.reproduce import reproduce as run_reproduce

    if seeds < 1:
        fail("--seeds must be at least 1")
    if not (max_time > 0 and math.isfinite(max_time)):
        fail("--max-time must be a positive number of seconds")
    output_folder(out)
    try:
        run_reproduce(out, seeds, max_time, lambda m: console.print(m), jobs=jobs, keep_missions=keep_missions)
    except OSError as exc:
        fail(f"--out {out}: cannot write: {exc}")
    console.print((out / "table.md").read_text())
    console.print(f"wrote {out / 'table.md'}, {out / 'results.json'} and figures in {out}")


def config_cmd() -> None:
    """Print the default mission configuration as YAML (edit a copy and pass it to run --config)."""
    from sarbot.mission.config import defaults_yaml

    typer.echo(defaults_yaml(), nl=False)


def register(app: typer.Typer) -> None:
    app.command("run")(run)
    app.command("reproduce")(reproduce)
    app.command("config")(config_cmd)
