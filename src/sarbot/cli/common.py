"""What every command shares: the consoles, the one-line error with exit code 2, the ``--scenario`` option.
Library code raises typed errors; only the CLI turns them into messages and exit codes, never a traceback."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

console = Console()
err_console = Console(stderr=True)

ScenarioOpt = Annotated[str, typer.Option("--scenario", "-s", help="built-in name or path to a scenario YAML")]


def fail(message: str) -> NoReturn:
    """Print ``error: message`` on stderr and exit with code 2 (bad input)."""
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def progress_bar() -> Progress:
    """A progress bar with a count (N/M) and the time elapsed."""
    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
    )


@contextlib.contextmanager
def graceful_interrupts() -> Iterator[None]:
    """SIGTERM handled as Ctrl-C; after the first, further Ctrl-C / SIGTERM wait for the report instead of
    cutting it short (they print a line and are otherwise ignored). Restores the handlers on exit."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    state = {"seen": 0}

    def handler(signum: int, frame: object) -> None:
        state["seen"] += 1
        if state["seen"] == 1:
            raise KeyboardInterrupt
        err_console.print("still writing the report; it will be there in a moment", highlight=False)

    old = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in old:
        signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


INTERRUPTED_EXIT = 130  # 128 + SIGINT, as shells report a job ended by Ctrl-C


def output_folder(path: Path, option: str = "--out") -> Path:
    """An output folder the command can write into, created now; otherwise one line and exit 2: an empty name
    or the working folder itself, a path that is a file or lies under one, one the system refuses (too long,
    no permission)."""
    try:
        if str(path) in ("", ".") or path.resolve() == Path.cwd().resolve():
            fail(f"{option} {str(path)!r}: give a folder of its own (not the working folder)")
        if path.exists() and not path.is_dir():
            fail(f"{option} {path}: exists and is not a folder")
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(f"{option} {path}: cannot create the folder: {exc.strerror or exc}")
    if not os.access(path, os.W_OK):
        fail(f"{option} {path}: not writable")
    return path


def output_file(path: Path, option: str) -> Path:
    """A file path the command can write (its folder created now); otherwise one line and exit 2."""
    if len(path.name.encode()) > 255:
        fail(f"{option} {path}: the file name is too long")
    if str(path) in ("", ".") or path.is_dir():
        fail(f"{option} {str(path)!r}: give a file path")
    if str(path.parent) not in ("", "."):
        if path.parent.exists() and not path.parent.is_dir():
            fail(f"{option} {path}: {path.parent} is not a folder")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            fail(f"{option} {path}: cannot create its folder: {exc.strerror or exc}")
    return path
