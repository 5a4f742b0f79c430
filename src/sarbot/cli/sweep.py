"""``sarbot sweep SPEC.yaml --out DIR [--jobs N] [--ray ADDRESS|auto]``: many missions, resumable
(docs/sweep.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from sarbot.cli.common import INTERRUPTED_EXIT, console, err_console, fail, graceful_interrupts, output_folder


def sweep(
    spec: Annotated[Path, typer.Argument(help="the sweep's YAML spec (scenarios, strategies, seeds, configs)")],
    out: Annotated[Path, typer.Option(help="output folder: one run folder per mission, summary.csv / .md")],
    jobs: Annotated[int | None, typer.Option(min=1, help="missions at once (default: the machine's cores)")] = None,
    ray: Annotated[
        str | None, typer.Option("--ray", help="run on Ray: HOST:PORT of a running head, or auto (a local instance)")
    ] = None,
) -> None:
    """Run every mission a spec names, on a local process pool or Ray; a mission finished before is skipped, a
    failed one recorded; then summary.csv, summary.md and figures."""
    from sarbot.runners.sweep import Outcome, SweepError, default_workers, load_spec, run_sweep

    if not spec.is_file():
        fail(f"{spec}: sweep spec not found")
    workers = jobs or default_workers()
    try:
        s = load_spec(spec)
        from sarbot.runners.sweep import check_ray_address, plan

        if ray is not None:
            check_ray_address(ray)
        output_folder(out)
        n = len(plan(s, spec, out))
    except SweepError as exc:
        fail(str(exc))
    backend = f"Ray ({ray})" if ray else f"{workers} local process(es)"
    console.print(f"[bold]sarbot sweep[/] {spec.name}: {n} missions on {backend} -> {out}")
    failed: list[Outcome] = []
    with (
        graceful_interrupts(),
        Progress(
            TextColumn("[progress.description]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=console,
        ) as bar,
    ):
        task = bar.add_task("missions", total=n)

        def on_progress(done: int, total: int, o: Outcome) -> None:
            bar.update(task, completed=done)
            if o.status == "failed":
                failed.append(o)
                j = o.job
                bar.console.print(f"failed: {j.scenario}/{j.strategy}/{j.config}/{j.seed}: {escape(o.error or '')}")

        try:
            outcomes = run_sweep(s, spec, out, workers, ray, on_progress)
        except SweepError as exc:
            fail(str(exc))
        except KeyboardInterrupt:
            err_console.print(
                f"interrupted: the missions finished so far are in {out}; run again to resume", soft_wrap=True
            )
            raise typer.Exit(INTERRUPTED_EXIT) from None
    skipped = sum(o.status == "skipped" for o in outcomes)
    console.print(
        f"{len(outcomes)} missions: {len(outcomes) - skipped - len(failed)} run, {skipped} finished before, "
        f"{len(failed)} failed -> {out / 'summary.md'}"
    )
    if failed:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    app.command("sweep")(sweep)
