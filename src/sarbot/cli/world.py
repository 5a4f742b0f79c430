"""World commands: ``scenarios``, ``make-scenario`` (a random building) and ``render`` (a top-down picture and an
onboard camera snapshot)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from sarbot.cli.common import ScenarioOpt, console, fail, output_file, output_folder
from sarbot.world.scenario import ScenarioError, builtin_names, load_scenario


def scenarios() -> None:
    """List the built-in scenarios."""
    for name in builtin_names():
        s = load_scenario(name)
        console.print(
            f"{name:10s} {s.size[0]:g} x {s.size[1]:g} m, {len(s.walls)} walls, "
            f"{len(s.obstacles)} obstacles, {len(s.fires)} fires, {len(s.victims)} victims"
        )


def make_scenario(
    out: Annotated[Path, typer.Option(help="scenario YAML to write")],
    seed: Annotated[int, typer.Option(min=0, max=2**63 - 1, help="seed of the random building")] = 1,
    layout: Annotated[
        str,
        typer.Option(
            help="offices (rooms off a corridor), hall (racks), rubble (nothing at right angles: diagonal walls, "
            "a round room, rubble at any angle), or random"
        ),
    ] = "random",
    size: Annotated[
        tuple[float, float] | None,
        typer.Option(help="the building's width and height (m, 8-120 each; default: drawn, 10-18 x 8-13)"),
    ] = None,
) -> None:
    """Write a random building (offices, a hall with racks, or rubble; clutter, fires, smoke, victims) as a
    scenario YAML for run --scenario."""
    import numpy as np

    from sarbot.core.atomic import atomic_write_text
    from sarbot.world.generate import LAYOUTS, MAX_GENERATED_SIDE_M, MIN_SIDE_M, random_building
    from sarbot.world.scenario import scenario_yaml

    if layout not in (*LAYOUTS, "random"):
        fail(f"--layout: '{layout}' is not one of {', '.join(LAYOUTS)}, random")
    if size is not None and not all(MIN_SIDE_M <= v <= MAX_GENERATED_SIDE_M for v in size):
        fail(f"--size {size[0]:g} {size[1]:g}: each side must lie in {MIN_SIDE_M:g}-{MAX_GENERATED_SIDE_M:g} m")
    output_file(out, "--out")
    scn = random_building(np.random.default_rng(seed), out.stem, None if layout == "random" else layout, size)
    how = f"sarbot make-scenario --seed {seed} --layout {layout}" + (f" --size {size[0]:g} {size[1]:g}" if size else "")
    try:
        atomic_write_text(out, scenario_yaml(scn, how))
    except OSError as exc:
        fail(f"{out}: cannot write: {exc}")
    console.print(
        f"wrote {out}: {scn.size[0]:g} x {scn.size[1]:g} m, {len(scn.walls)} walls, {len(scn.obstacles)} obstacles, "
        f"{len(scn.fires)} fires, {len(scn.smoke)} smoke, {len(scn.victims)} victims"
    )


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
        fail(str(exc))
    sx, sy, syaw = scn.robot.start
    for name, v in (("--x", x), ("--y", y), ("--yaw-deg", yaw_deg)):
        if v is not None and not math.isfinite(v):
            fail(f"{name} {v}: must be a finite number")
    pose = Pose2D(sx if x is None else x, sy if y is None else y, syaw if yaw_deg is None else math.radians(yaw_deg))
    robot = MujocoRobot(scn)
    robot.teleport(pose)
    try:
        top = robot.render_topdown()
        rgb, depth = robot.capture()
    except RenderError as exc:
        fail(str(exc))
    d = depth.depth_m
    finite = np.isfinite(d)
    vis = np.zeros(d.shape, dtype=np.uint8)
    if finite.any():
        vis[finite] = (255 * (1 - np.clip(d[finite] / 8.0, 0, 1))).astype(np.uint8)
    output_folder(out)
    save_png(out / "topdown.png", top)
    save_png(out / "camera.png", rgb.rgb)
    save_png(out / "depth.png", np.repeat(vis[..., None], 3, axis=2))
    robot.close()
    console.print(f"wrote {out / 'topdown.png'}, {out / 'camera.png'}, {out / 'depth.png'}")


def register(app: typer.Typer) -> None:
    app.command("scenarios")(scenarios)
    app.command("make-scenario")(make_scenario)
    app.command("render")(render)
