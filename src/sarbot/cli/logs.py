"""Recorded-data commands: ``slam-log`` (SLAM on a Carmen log) and ``replay`` (a ROS 2 bag through SLAM and
perception)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from sarbot.cli.common import console, fail, output_folder


def slam_log(
    file: Annotated[Path, typer.Argument(help="Carmen log (FLASER lines), plain or .gz")],
    out: Annotated[Path | None, typer.Option(help="output folder (default runs/slam-<name>/)")] = None,
    seed: Annotated[int, typer.Option(min=0, max=2**63 - 1, help="seed of the synthetic odometry noise")] = 1,
    odometry: Annotated[
        str,
        typer.Option(
            help="synthetic (seeded noise on the log's corrected poses), log (the log's poses are raw odometry), "
            "auto (log when --reference or --odometry-file is given, synthetic otherwise)"
        ),
    ] = "auto",
    odometry_file: Annotated[
        Path | None, typer.Option(help="raw odometry per scan, JSON {map: {stamp: {x, y, theta, range}}}")
    ] = None,
    reference: Annotated[
        Path | None,
        typer.Option(help="a corrected Carmen log of the same run: the reference poses, paired by stamp or ranges"),
    ] = None,
    relations: Annotated[
        Path | None, typer.Option(help="relations file (t1 t2 x y z roll pitch yaw): Kuemmerle et al. 2009 errors")
    ] = None,
) -> None:
    """SLAM on a recorded Carmen log: trajectory (TUM), map (PGM/YAML/PNG), pose graph (g2o), closures.csv,
    error.png, metrics.json."""
    from sarbot.runners.slam_log import run_carmen
    from sarbot.slam.carmen import CarmenFormatError
    from sarbot.slam.grid_map import MapExtentError

    if odometry not in ("auto", "synthetic", "log"):
        fail(f"--odometry {odometry!r}: choose one of auto, synthetic, log")
    for option, path in (("", file), ("--odometry-file ", odometry_file), ("--reference ", reference)):
        if path is not None and not path.is_file():
            fail(f"{option}{path}: file not found")
    if relations is not None and not relations.is_file():
        fail(f"--relations {relations}: file not found")
    out_dir = output_folder(out or Path("runs") / f"slam-{file.name.split('.')[0]}")
    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} scans"),
        TimeElapsedColumn(),
        console=console,
    ) as bar:
        task = bar.add_task(f"SLAM {file.name}", total=None)
        try:
            m = run_carmen(
                file,
                out_dir,
                seed,
                on_progress=lambda k, n: bar.update(task, completed=k, total=n),
                odometry=odometry,  # type: ignore[arg-type]
                odometry_file=odometry_file,
                reference=reference,
                relations=relations,
            )
        except (CarmenFormatError, MapExtentError) as exc:
            fail(f"{file}: {exc}" if isinstance(exc, MapExtentError) else str(exc))
        except OSError as exc:
            fail(f"--out {out_dir}: cannot write: {exc}")
    for w in m["warnings"]:
        console.print(f"[yellow]warning:[/] {w}")
    table = Table(
        title=f"{m['log']}: {m['scans']} scans, {m['keyframes']} keyframes, odometry {m['odometry']['source']}"
    )
    for col in ("", "RPE trans (m)", "RPE rot (deg)", "ATE aligned (m)", "relations (m)"):
        table.add_column(col, justify="right")
    for name in ("slam", "odometry_only"):
        r = m[name]
        rel = r.get("relations")
        table.add_row(
            name.replace("_only", ""),
            f"{r['rpe_trans_m']['mean']:.4f} +- {r['rpe_trans_m']['std']:.4f}" if "rpe_trans_m" in r else "-",
            f"{r['rpe_rot_deg']['mean']:.3f} +- {r['rpe_rot_deg']['std']:.3f}" if "rpe_rot_deg" in r else "-",
            f"{r['ate_aligned_m']['mean']:.3f} (max {r['ate_aligned_m']['max']:.3f})" if "ate_aligned_m" in r else "-",
            f"{rel['trans_m']['mean']:.4f} +- {rel['trans_m']['std']:.4f} ({rel['used']})"
            if rel and rel["used"]
            else "-",
        )
    console.print(table)
    ref = m["reference"]
    console.print(
        f"reference: {ref['paired']} of {ref['of']} scans paired ({ref['method'] or 'none'}); loop closures "
        f"{m['loop_closures']} of {m['closure_attempts']} attempts; map consistency {m['map_consistency']['slam']}; "
        f"malformed lines skipped {m['malformed_lines']}; wall time {m['wall_time_s']} s -> {out_dir / 'metrics.json'}"
    )


def replay(
    bag: Annotated[Path, typer.Argument(help="a rosbag2 folder (MCAP or SQLite) with /scan and /odom")],
    out: Annotated[Path | None, typer.Option(help="output folder (default runs/replay-<name>/)")] = None,
    no_camera: Annotated[bool, typer.Option("--no-camera", help="skip the camera topic")] = False,
    detections: Annotated[
        str, typer.Option(help="hazards (the hazards at the end), paper (a DETECTION SUMMARY block per detection)")
    ] = "hazards",
    quiet: Annotated[bool, typer.Option("--quiet", help="no detection blocks")] = False,
) -> None:
    """Replay a recorded ROS 2 bag through SLAM and perception; write the map, trajectory and report."""
    from sarbot.io.bag import BagError
    from sarbot.mission.config import MissionConfig, speckle_params
    from sarbot.perception.node import DetectionEvent, summary_lines
    from sarbot.runners.replay import replay_bag

    if detections not in ("hazards", "paper"):
        fail(f"--detections {detections!r}: choose one of hazards, paper")
    if not bag.exists():
        fail(f"{bag}: no such bag folder or file")
    out_dir = output_folder(out or Path("runs") / f"replay-{bag.name}")

    def on_detection(e: DetectionEvent) -> None:
        if detections == "paper" and not quiet:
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
        fail(str(exc))
    s = report["slam"]
    console.print(
        f"{report['scans']} scans, {report['camera_frames']} camera frames, {s['keyframes']} keyframes, "
        f"{s['loop_closures']} loop closures, SLAM error mean/max {s['ate_mean_m']}/{s['ate_max_m']} m, "
        f"{len(report['hazards'])} hazards, {report['wall_time_s']} s -> {out_dir / 'report.json'}"
    )
    if detections == "hazards" and not quiet:
        for h in report["hazards"]:
            console.print(f"{h['kind']:6s} at ({h['x']:6.2f}, {h['y']:6.2f}) m, {h['views']} views", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("slam-log")(slam_log)
    app.command("replay")(replay)
