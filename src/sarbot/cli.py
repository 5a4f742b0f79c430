"""The ``sarbot`` command line (DESIGN.md section 3). Library code raises typed errors; only this module turns
them into one-line messages and exit codes (2 for bad input), never a traceback."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from sarbot.cli_detector import register as register_detector_commands
from sarbot.cli_plugins import register as register_plugin_commands
from sarbot.core.grid import MapFormatError
from sarbot.world.scenario import ScenarioError, builtin_names, load_scenario

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="sarbot: autonomous search-and-rescue robot stack (MuJoCo simulation).",
)
console = Console()
err_console = Console(stderr=True)

USER_ERRORS: tuple[type[Exception], ...] = (ScenarioError, MapFormatError, FileNotFoundError)


def _fail(message: str) -> None:
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


ScenarioOpt = Annotated[str, typer.Option("--scenario", "-s", help="built-in name or path to a scenario YAML")]


@app.command()
def run(
    scenario: ScenarioOpt = "warehouse",
    strategy: Annotated[
        str, typer.Option(help="exploration: gain, tour (sarbot), largest (reference), nearest, random, scripted")
    ] = "gain",
    seed: Annotated[int, typer.Option(help="seed of every random draw")] = 1,
    max_time: Annotated[float, typer.Option("--max-time", help="sim-time limit (s)")] = 900.0,
    out: Annotated[Path | None, typer.Option(help="output folder (default runs/<timestamp>/)")] = None,
    config: Annotated[
        Path | None, typer.Option(help="YAML overriding any part of the defaults (sarbot config)")
    ] = None,
    no_camera: Annotated[bool, typer.Option("--no-camera", help="skip camera frames")] = False,
    record: Annotated[bool, typer.Option("--record", help="also record a ROS 2 bag (MCAP) into OUT/bag")] = False,
    live: Annotated[bool, typer.Option("--live", help="serve a live Foxglove view (ws://127.0.0.1:PORT)")] = False,
    live_port: Annotated[int, typer.Option("--live-port", min=0, max=65535, help="port of the live view")] = 8765,
    video: Annotated[bool, typer.Option("--video", help="also write OUT/mission.gif")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="no DETECTION SUMMARY blocks")] = False,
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

    if strategy == "scripted" and (record or live or video):
        _fail("--record, --live and --video need an autonomous strategy (not scripted)")
    if not (max_time > 0 and math.isfinite(max_time)):
        _fail("--max-time must be a positive number of seconds")
    try:
        scn = load_scenario(scenario)
        specs = load_plugin_specs(plugin or [])  # first: the config may name what they register
        cfg = with_plugins(load_config(config), specs)
    except (ScenarioError, ConfigError) as exc:
        _fail(str(exc))
    except PluginError as exc:
        _fail(f"--plugin: {exc}")
    # the strategies known now: the built-in ones and those the plugins registered
    if strategy not in [*strategy_names(), "scripted"]:
        _fail(f"--strategy {strategy!r}: choose one of {', '.join([*strategy_names(), 'scripted'])}")
    if strategy != "scripted":
        try:
            check_strategy_options(cfg, strategy)
        except ConfigError as exc:
            _fail(f"{config}: {exc}" if config else str(exc))
    out_dir = out or default_run_dir()
    console.print(f"[bold]sarbot run[/] scenario={scn.name} strategy={strategy} seed={seed} -> {out_dir}")
    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        console=console,
        transient=False,
    ) as progress:
        task = progress.add_task("sim time", total=max_time, info="")
        try:
            if strategy == "scripted":
                from sarbot.mission.scripted_run import run_scripted

                def on_scripted(t: float, info: dict[str, Any]) -> None:
                    progress.update(
                        task,
                        completed=t,
                        info=f"t={t:6.1f} s  waypoint {info['waypoint']}/"
                        f"{info['waypoints']}  coverage {100 * info['coverage']:5.1f} %",
                    )

                report = run_scripted(scn, seed, max_time, out_dir, cfg.sim, cfg.slam, not no_camera, on_scripted)
            else:
                from sarbot.mission.run import run_mission
                from sarbot.mission.runner import Mission

                def on_tick(m: Mission) -> None:
                    t = m.robot.time_s
                    if int(t * 10) % 10:
                        return
                    cov = m.log.coverage[-1][1] if m.log.coverage else 0.0
                    hz = m.perception.hazards() if m.perception is not None else []
                    found = "  ".join(f"{k} {sum(h.kind == k for h in hz)}" for k in ("fire", "smoke", "victim"))
                    progress.update(
                        task,
                        completed=t,
                        info=f"t={t:6.1f} s  coverage {100 * cov:5.1f} %  hazards: {found}  "
                        f"goals {m.nav.stats.goals_sent}  collisions {m.collisions()}",
                    )

                from sarbot.perception.node import DetectionEvent, summary_lines

                def on_detection(e: DetectionEvent) -> None:
                    if not quiet:
                        progress.console.print("\n".join(summary_lines(e)), highlight=False)

                from sarbot.mission.run import Recording

                rec = Recording(
                    bag=out_dir / "bag" if record else None,
                    live_port=live_port if live else None,
                    video=out_dir / "mission.gif" if video else None,
                )
                if live:
                    progress.console.print(f"live view: open Foxglove on ws://127.0.0.1:{live_port}")
                report = run_mission(
                    scn, strategy, seed, max_time, out_dir, cfg, not no_camera, on_tick, on_detection, rec
                )
        except RenderError as exc:
            _fail(str(exc))
        except (BagError, ModelError, OSError) as exc:
            _fail(str(exc))
        progress.update(task, completed=max_time)
    table = Table(title=f"mission {scn.name} ({strategy}, seed {seed})")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for key in ("termination", "sim_time_s", "wall_time_s", "path_length_m"):
        table.add_row(key, str(report[key]))
    table.add_row("coverage", f"{report['coverage']:.4f}")
    table.add_row(
        "time to 75 % / 90 % / 99 % (s)",
        f"{report['time_to_75_s']} / {report['time_to_90_s']} / {report.get('time_to_99_s')}",
    )
    nav = report["navigation"]
    table.add_row("goals sent / succeeded", f"{nav['goals_sent']} / {nav['goals_succeeded']}")
    table.add_row("collisions / recoveries", f"{nav['collisions']} / {nav['recovery_events']}")
    slam = report["slam"]
    table.add_row("SLAM error mean / max (m)", f"{slam['ate_mean_m']} / {slam['ate_max_m']}")
    table.add_row("loop closures", str(slam["loop_closures"]))
    hs = report["hazard_summary"]
    for kind in ("fire", "victim", "smoke"):
        k = hs.get(kind)
        if k is None or (kind == "smoke" and not k["truth"] and not k["found"]):
            continue
        table.add_row(f"{kind}s found / truth (mean error m)", f"{k['found']} / {k['truth']} ({k['mean_error_m']})")
    table.add_row("false reports", str(hs["false_reports"]))
    table.add_row("real-time factor", f"{report['sim_time_s'] / max(report['wall_time_s'], 1e-9):.1f}x")
    console.print(table)
    console.print(f"report: {out_dir / 'report.json'}")


@app.command()
def reproduce(
    seeds: Annotated[int, typer.Option(help="seeds per strategy")] = 3,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/reproduce"),
    max_time: Annotated[float, typer.Option("--max-time", help="sim-time limit per mission (s)")] = 600.0,
) -> None:
    """The reference's experiments: strategies x seeds, localization vs views, detection vs angle; table + figures."""
    from sarbot.mission.reproduce import reproduce as run_reproduce

    if seeds < 1:
        _fail("--seeds must be at least 1")
    run_reproduce(out, seeds, max_time, on_progress=lambda m: console.print(m))
    console.print((out / "table.md").read_text())
    console.print(f"wrote {out / 'table.md'}, {out / 'results.json'} and figures in {out}")


@app.command("config")
def config_cmd() -> None:
    """Print the default mission configuration as YAML (edit a copy and pass it to run --config)."""
    from sarbot.mission.config import defaults_yaml

    typer.echo(defaults_yaml(), nl=False)


@app.command()
def render(
    scenario: ScenarioOpt = "warehouse",
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/render"),
    x: Annotated[float | None, typer.Option(help="camera pose x (m); default the robot start")] = None,
    y: Annotated[float | None, typer.Option(help="camera pose y (m)")] = None,
    yaw_deg: Annotated[float | None, typer.Option("--yaw-deg", help="camera pose yaw (degrees)")] = None,
) -> None:
    """Write a top-down picture of a scenario and an onboard camera snapshot (RGB + depth)."""
    import numpy as np

    from sarbot.core.transforms import Pose2D
    from sarbot.sim.backend import MujocoRobot
    from sarbot.sim.camera import RenderError
    from sarbot.viz.maps import save_png

    try:
        scn = load_scenario(scenario)
    except ScenarioError as exc:
        _fail(str(exc))
    sx, sy, syaw = scn.robot.start
    pose = Pose2D(sx if x is None else x, sy if y is None else y, syaw if yaw_deg is None else math.radians(yaw_deg))
    robot = MujocoRobot(scn)
    robot.teleport(pose)
    try:
        top = robot.render_topdown()
        rgb, depth = robot.capture()
    except RenderError as exc:
        _fail(str(exc))
    d = depth.depth_m
    finite = np.isfinite(d)
    vis = np.zeros(d.shape, dtype=np.uint8)
    if finite.any():
        vis[finite] = (255 * (1 - np.clip(d[finite] / 8.0, 0, 1))).astype(np.uint8)
    save_png(out / "topdown.png", top)
    save_png(out / "camera.png", rgb.rgb)
    save_png(out / "depth.png", np.repeat(vis[..., None], 3, axis=2))
    robot.close()
    console.print(f"wrote {out / 'topdown.png'}, {out / 'camera.png'}, {out / 'depth.png'}")


@app.command("slam-log")
def slam_log(
    file: Annotated[Path, typer.Argument(help="Carmen log (FLASER lines), plain or .gz")],
    out: Annotated[Path | None, typer.Option(help="output folder (default runs/slam-<name>/)")] = None,
    seed: Annotated[int, typer.Option(help="seed of the synthetic odometry noise")] = 1,
) -> None:
    """SLAM on a recorded Carmen log: trajectory (TUM), map (PGM/YAML/PNG), pose graph (g2o), metrics.json."""
    from sarbot.mission.slam_log import run_carmen
    from sarbot.slam.carmen import CarmenFormatError

    if not file.is_file():
        _fail(f"{file}: file not found")
    out_dir = out or Path("runs") / f"slam-{file.name.split('.')[0]}"
    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} scans"),
        TimeElapsedColumn(),
        console=console,
    ) as bar:
        task = bar.add_task(f"SLAM {file.name}", total=None)
        try:
            m = run_carmen(file, out_dir, seed, on_progress=lambda k, n: bar.update(task, completed=k, total=n))
        except CarmenFormatError as exc:
            _fail(str(exc))
    table = Table(title=f"{m['log']}: {m['scans']} scans, {m['keyframes']} keyframes, seed {seed}")
    for col in ("", "RPE trans (m)", "RPE rot (deg)", "ATE aligned (m)"):
        table.add_column(col, justify="right")
    for name in ("slam", "odometry"):
        r = m[name]
        table.add_row(
            name,
            f"{r['rpe_trans_m']['mean']:.4f} +- {r['rpe_trans_m']['std']:.4f}",
            f"{r['rpe_rot_deg']['mean']:.3f} +- {r['rpe_rot_deg']['std']:.3f}",
            f"{r['ate_aligned_m']['mean']:.3f} (max {r['ate_aligned_m']['max']:.3f})",
        )
    console.print(table)
    console.print(
        f"loop closures {m['loop_closures']}, malformed lines skipped {m['malformed_lines']}, "
        f"wall time {m['wall_time_s']} s -> {out_dir / 'metrics.json'}"
    )


@app.command()
def replay(
    bag: Annotated[Path, typer.Argument(help="a rosbag2 folder (MCAP or SQLite) with /scan and /odom")],
    out: Annotated[Path | None, typer.Option(help="output folder (default runs/replay-<name>/)")] = None,
    no_camera: Annotated[bool, typer.Option("--no-camera", help="skip the camera topic")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="no DETECTION SUMMARY blocks")] = False,
) -> None:
    """Replay a recorded ROS 2 bag through SLAM and perception; write the map, trajectory and report."""
    from sarbot.io.bag import BagError
    from sarbot.mission.config import MissionConfig, speckle_params
    from sarbot.mission.replay import replay_bag
    from sarbot.perception.node import DetectionEvent, summary_lines

    out_dir = out or Path("runs") / f"replay-{bag.name}"

    def on_detection(e: DetectionEvent) -> None:
        if not quiet:
            console.print("\n".join(summary_lines(e)), highlight=False)

    try:
        with console.status(f"replaying {bag}"):
            report = replay_bag(
                bag,
                out_dir,
                perception=not no_camera,
                on_detection=on_detection,
                speckle=speckle_params(MissionConfig()),  # the scan filter of a default mission, if any
            )
    except BagError as exc:
        _fail(str(exc))
    s = report["slam"]
    console.print(
        f"{report['scans']} scans, {report['camera_frames']} camera frames, {s['keyframes']} keyframes, "
        f"{s['loop_closures']} loop closures, SLAM error mean/max {s['ate_mean_m']}/{s['ate_max_m']} m, "
        f"{len(report['hazards'])} hazards, {report['wall_time_s']} s -> {out_dir / 'report.json'}"
    )


@app.command()
def navigate(
    goal: Annotated[tuple[float, float], typer.Option(help="goal X Y in the world frame (m)")],
    then: Annotated[
        list[str] | None, typer.Option(help="further goals, each 'X,Y' (repeat the option for a sequence)")
    ] = None,
    scenario: ScenarioOpt = "warehouse",
    planner: Annotated[str, typer.Option(help="global planner: dijkstra, astar or a plugin's")] = "dijkstra",
    seed: Annotated[int, typer.Option(help="seed of the sensor noise")] = 1,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/navigate"),
    plugin: Annotated[
        list[str] | None, typer.Option("--plugin", help="a plugin registering planners etc. (file or module)")
    ] = None,
) -> None:
    """Drive to goals on the scenario's known floor plan (pose from SLAM, obstacles from the live scan)."""
    import numpy as np

    from sarbot.core.atomic import atomic_write_json
    from sarbot.core.plugins import PluginError, load_plugins
    from sarbot.mission.navigate import navigate_goals
    from sarbot.nav.navigator import NavParams
    from sarbot.nav.planner import planner_names
    from sarbot.sim.backend import MujocoRobot
    from sarbot.viz.maps import draw_markers, draw_path, grid_image, save_png
    from sarbot.world.geometry import rasterize

    goals = [goal]
    for item in then or []:
        try:
            gx, gy = (float(v) for v in item.split(","))
        except ValueError:
            _fail(f"--then {item!r}: expected X,Y (two numbers separated by a comma)")
        goals.append((gx, gy))
    try:
        load_plugins(plugin or [], entry_points=False)
    except PluginError as exc:
        _fail(f"--plugin: {exc}")
    if planner not in planner_names():
        _fail(f"--planner {planner!r}: choose one of {', '.join(planner_names())}")
    try:
        scn = load_scenario(scenario)
    except ScenarioError as exc:
        _fail(str(exc))
    robot = MujocoRobot(scn, rng=np.random.default_rng(seed))
    grid = rasterize(scn)
    run, nav = navigate_goals(robot, grid, goals, NavParams(planner=planner))
    gt = robot.ground_truth()
    table = Table(title=f"navigate {scn.name} ({planner})")
    for col in ("goal", "status", "reason"):
        table.add_column(col)
    for h in run.handles:
        table.add_row(f"({h.goal_xy[0]:g}, {h.goal_xy[1]:g})", h.status.value, h.reason)
    console.print(table)
    st = nav.stats
    console.print(
        f"sim {robot.time_s:.1f} s, wall {run.wall_s:.1f} s, collisions {gt.collisions}, "
        f"recoveries {st.recovery_events}, plans {st.plans}"
    )
    out.mkdir(parents=True, exist_ok=True)
    img = grid_image(grid, 2)
    for p in run.planned:
        draw_path(img, grid, 2, p, (120, 120, 255), 1)
    draw_path(img, grid, 2, [(p.x, p.y) for p in run.truth_path], (30, 160, 30))
    draw_markers(img, grid, 2, goals, (220, 40, 40), labels=[str(k + 1) for k in range(len(goals))])
    save_png(out / "navigate.png", img)
    atomic_write_json(
        out / "navigate.json",
        {
            "scenario": scn.name,
            "planner": planner,
            "seed": seed,
            "sim_time_s": round(robot.time_s, 2),
            "goals": [{"goal": list(h.goal_xy), "status": h.status.value, "reason": h.reason} for h in run.handles],
            "goals_sent": st.goals_sent,
            "goals_succeeded": st.goals_succeeded,
            "recovery_events": st.recovery_events,
            "collisions": gt.collisions,
            "mean_goal_distance_m": round(st.mean_goal_distance_m, 3),
        },
    )
    robot.close()
    console.print(f"wrote {out / 'navigate.png'} and {out / 'navigate.json'}")
    if any(h.status.value != "succeeded" for h in run.handles):
        raise typer.Exit(1)


@app.command()
def scenarios() -> None:
    """List the built-in scenarios."""
    for name in builtin_names():
        s = load_scenario(name)
        console.print(
            f"{name:10s} {s.size[0]:g} x {s.size[1]:g} m, {len(s.walls)} walls, "
            f"{len(s.obstacles)} obstacles, {len(s.fires)} fires, {len(s.victims)} victims"
        )


@app.command("make-scenario")
def make_scenario(
    out: Annotated[Path, typer.Option(help="scenario YAML to write")],
    seed: Annotated[int, typer.Option(help="seed of the random building")] = 1,
    layout: Annotated[str, typer.Option(help="offices (rooms off a corridor), hall (racks), or random")] = "random",
) -> None:
    """Write a random building (offices or a hall with racks; clutter, fires, smoke, victims) as a scenario YAML
    for run --scenario."""
    import numpy as np

    from sarbot.core.atomic import atomic_write_text
    from sarbot.world.generate import LAYOUTS, random_building
    from sarbot.world.scenario import scenario_yaml

    if layout not in (*LAYOUTS, "random"):
        _fail(f"--layout: '{layout}' is not one of {', '.join(LAYOUTS)}, random")
    scn = random_building(np.random.default_rng(seed), out.stem, None if layout == "random" else layout)
    try:
        atomic_write_text(out, scenario_yaml(scn, f"sarbot make-scenario --seed {seed} --layout {layout}"))
    except OSError as exc:
        _fail(f"{out}: cannot write: {exc}")
    console.print(
        f"wrote {out}: {scn.size[0]:g} x {scn.size[1]:g} m, {len(scn.walls)} walls, {len(scn.obstacles)} obstacles, "
        f"{len(scn.fires)} fires, {len(scn.smoke)} smoke, {len(scn.victims)} victims"
    )


register_detector_commands(app)
register_plugin_commands(app)


@app.callback()
def _load_installed_plugins() -> None:
    """The installed plugins (entry points of the group sarbot.plugins) register before any command runs."""
    from sarbot.core.plugins import PluginError, load_plugins

    try:
        load_plugins()
    except PluginError as exc:
        _fail(str(exc))


def main() -> None:
    try:
        app()
    except USER_ERRORS as exc:  # a bad input that slipped past a command's own checks
        err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        sys.exit(2)


if __name__ == "__main__":
    main()
