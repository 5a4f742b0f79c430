"""The ``sarbot`` command line (DESIGN.md section 3): one module per command group, each calling the layers'
public entry points. Only the CLI prints errors and sets exit codes (2 for bad input), never a traceback."""

from __future__ import annotations

import sys

import typer
from rich.markup import escape

from sarbot.cli import detector, logs, mission, nav, plugins, ros2, sweep, world
from sarbot.cli.common import err_console, fail
from sarbot.core.grid import MapFormatError
from sarbot.world.scenario import ScenarioError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="sarbot: autonomous search-and-rescue robot stack (MuJoCo simulation).",
)

USER_ERRORS: tuple[type[Exception], ...] = (ScenarioError, MapFormatError, FileNotFoundError)

for group in (mission, world, logs, nav, detector, plugins, sweep, ros2):
    group.register(app)


@app.callback()
def _load_installed_plugins() -> None:
    """The installed plugins (entry points of the group sarbot.plugins) register before any command runs."""
    from sarbot.core.plugins import PluginError, load_plugins

    try:
        load_plugins()
    except PluginError as exc:
        fail(str(exc))


def main() -> None:
    try:
        app()
    except USER_ERRORS as exc:  # a bad input that slipped past a command's own checks
        err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        sys.exit(2)
