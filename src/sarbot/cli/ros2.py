"""``sarbot sim-serve``: the simulator as a ROS 2 TurtleBot3 Waffle over DDS (docs/ros2.md)."""

from __future__ import annotations

from typing import Annotated

import typer

from sarbot.cli.common import ScenarioOpt, console, fail, graceful_interrupts
from sarbot.world.scenario import ScenarioError, load_scenario


def sim_serve(
    scenario: ScenarioOpt = "warehouse",
    rate: Annotated[float, typer.Option(min=0.0, max=100.0, help="times real time (0: as fast as it goes)")] = 1.0,
    ros_domain: Annotated[int | None, typer.Option("--ros-domain", min=0, max=232, help="ROS_DOMAIN_ID")] = None,
    seed: Annotated[int, typer.Option(min=0, max=2**63 - 1, help="seed of the sensor noise")] = 1,
    camera_hz: Annotated[float, typer.Option("--camera-hz", min=0.0, max=60.0, help="0: no camera topics")] = 5.0,
    max_time: Annotated[float | None, typer.Option("--max-time", min=0.0, help="stop after this sim time")] = None,
) -> None:
    """Serve a scenario's simulated TurtleBot3 Waffle on ROS 2 (/scan, /odom, /tf, /tf_static, camera, /clock;
    it follows /cmd_vel) for SLAM Toolbox, Nav2, RViz2 or sarbot run --robot ros2. Ctrl-C ends it."""
    from sarbot.io.dds import DdsUnavailableError
    from sarbot.runners.sim_serve import ServeOptions, SimServer

    try:
        scn = load_scenario(scenario)
        server = SimServer(scn, ServeOptions(rate=rate, domain=ros_domain, camera_hz=camera_hz, seed=seed))
    except ScenarioError as exc:
        fail(str(exc))
    except (DdsUnavailableError, ValueError) as exc:
        fail(str(exc))
    console.print(
        f"[bold]sarbot sim-serve[/] {scn.name} on ROS domain {server.bus.domain} at {rate:g}x real time "
        "(Ctrl-C to stop)"
    )
    try:
        with graceful_interrupts():
            server.serve(until_s=max_time)
    except KeyboardInterrupt:
        pass
    finally:
        console.print(f"stopped at {server.robot.time_s:.1f} s of sim time, {server.commands} commands received")
        server.close()


def register(app: typer.Typer) -> None:
    app.command("sim-serve")(sim_serve)
