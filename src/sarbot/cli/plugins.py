"""The ``sarbot plugins`` command: what can be chosen by name (docs/extending.md). Registered on the main app by
:func:`register`."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.table import Table

from sarbot.cli.common import console, fail


def plugins_cmd(
    plugin: Annotated[
        list[str] | None, typer.Option("--plugin", help="also load this plugin (Python file or module); repeatable")
    ] = None,
) -> None:
    """List what can be chosen by name: strategies, planners, controllers, fire detectors (built-in, from the
    installed plugins and from --plugin; docs/extending.md)."""
    from sarbot.core.plugins import PluginError, load_plugins, loaded_plugins

    try:
        load_plugins(plugin or [], entry_points=False)
    except PluginError as exc:
        fail(f"--plugin: {exc}")
    from sarbot.explore.strategies import strategy_names
    from sarbot.nav.controllers import controller_names
    from sarbot.nav.planner import planner_names
    from sarbot.perception.fire import fire_detector_names

    table = Table(title="sarbot registries")
    table.add_column("kind")
    table.add_column("names (choose with)")
    table.add_row("exploration strategy", f"{', '.join(strategy_names())} (run --strategy)")
    table.add_row("global planner", f"{', '.join(planner_names())} (config nav.planner)")
    table.add_row("local planner", f"{', '.join(controller_names())} (config nav.controller)")
    table.add_row("fire detector", f"{', '.join(fire_detector_names())} (config perception.fire_detector)")
    console.print(table)
    loaded = loaded_plugins()
    console.print(f"plugins loaded: {', '.join(loaded) if loaded else 'none'}")


def register(app: typer.Typer) -> None:
    app.command("plugins")(plugins_cmd)
