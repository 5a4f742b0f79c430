"""``sarbot navigate``: goals on a scenario's known floor plan."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from sarbot.cli.common import ScenarioOpt, console, fail, output_folder
from sarbot.world.scenario import ScenarioError, load_scenario


def navigate(
    goal: Annotated[tuple[float, float], typer.Option(help="goal X Y in the world frame (m)")],
    then: Annotated[
        list[str] | None, typer.Option(help="further goals, each 'X,Y' (repeat the option for a sequence)")
    ] = None,
    scenario: ScenarioOpt = "warehouse",
    planner: Annotated[str, typer.Option(help="global planner: dijkstra, astar or a plugin's")] = "dijkstra",
    seed: Annotated[int, typer.Option(min=0, max=2**63 - 1, help="seed of the sensor noise")] = 1,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/navigate"),
    plugin: Annotated[
        list[str] | None, typer.Option("--plugin", help="a plugin registering planners etc. (file or module)")
    ] = None,
) -> None:
    """Drive to goals on the scenario's known floor plan (pose from SLAM, obstacles from the live scan)."""
    import numpy as np

    from sarbot.core.atomic import atomic_write_json
    from sarbot.core.plugins import PluginError, load_plugins
    from sarbot.nav.navigator import NavParams
    from sarbot.nav.planner import planner_names
    from sarbot.runners.navigate import navigate_goals
    from sarbot.sim.backend import MujocoRobot
    from sarbot.viz.maps import draw_markers, draw_path, grid_image, save_png
    from sarbot.world.geometry import rasterize

    goals = [goal]
    for item in then or []:
        try:
            gx, gy = (float(v) for v in item.split(","))
        except ValueError:
            fail(f"--then {item!r}: expected X,Y (two numbers separated by a comma)")
        goals.append((gx, gy))
    for gx, gy in goals:
        if not (math.isfinite(gx) and math.isfinite(gy)):
            fail(f"--goal/--then ({gx}, {gy}): coordinates must be finite numbers (m)")
    try:
        load_plugins(plugin or [], entry_points=False)
    except PluginError as exc:
        fail(f"--plugin: {exc}")
    if planner not in planner_names():
        fail(f"--planner {planner!r}: choose one of {', '.join(planner_names())}")
    try:
        scn = load_scenario(scenario)
    except ScenarioError as exc:
        fail(str(exc))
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
    output_folder(out)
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


def register(app: typer.Typer) -> None:
    app.command("navigate")(navigate)
