"""SLAM benchmark: every shared Carmen log under the one configuration, with synthetic odometry (seeded) and
with the real odometry where a log has it; the simulated warehouse loop; per-keyframe cost of one log.

Run: ``.venv/bin/python benchmarks/slam.py --logs all --seeds 3 [--jobs 2] [--sim] [--profile freiburg-079]
[--check-references]``.
Prints one table (markdown): RPE over consecutive keyframes, ATE after alignment (mean / max), the Kuemmerle
relations where a relations file exists, loop closures accepted / attempted and how many accepted ones are off the
reference (their match more than 15 cm or 1.5 degrees from the reference's relative pose), map consistency of the
SLAM's and the reference's poses, wall time. Targets: ATE mean <= 0.10 m and max <= 0.30 m, RPE <= 0.03 m and 0.5 deg on
every log (fhw: 0.20 / 0.60 m); Intel with real odometry ATE <= 0.10 m, relations <= 0.03 m; CSAIL from its raw
log ATE <= 0.05 m; Freiburg 079 under 60 s on 2 cores; sim loop ATE <= 2 cm mean, <= 5 cm max.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from sarbot.core.messages import Odometry
from sarbot.core.trajectory import path_length_m
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.runners.scripted import ScriptedDrive
from sarbot.runners.slam_log import LOG_CONFIG, prepare_inputs, run_carmen
from sarbot.sim.backend import MujocoRobot
from sarbot.slam import loop_closure as loop_module
from sarbot.slam import node as node_module
from sarbot.slam.node import SlamNode
from sarbot.world.scenario import load_scenario

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "carmen"
WAREHOUSE_LOOP = [(6.3, 0.0), (6.3, 6.0), (-6.0, 6.0), (-6.0, -6.3), (6.3, -6.3), (6.3, 0.0), (6.3, 6.0)]
# (log, odometry) -> the file and the slam-log options; synthetic odometry runs once per seed, real odometry once
RUNS: dict[tuple[str, str], tuple[str, dict[str, str]]] = {
    ("intel", "synthetic"): ("intel-corrected.log.gz", {}),
    ("intel", "real"): (
        "intel-corrected.log.gz",
        {"odometry_file": "intel-odometry-raw.json.gz", "relations": "intel.relations.gz"},
    ),
    ("freiburg-079", "synthetic"): ("freiburg-079-corrected.log.gz", {}),
    ("aces", "synthetic"): ("aces-corrected.log.gz", {}),
    ("fhw", "synthetic"): ("fhw-corrected.log.gz", {}),
    ("edmonton", "synthetic"): ("edmonton-corrected.log.gz", {}),
    ("mit-csail", "real"): ("mit-csail-raw.clf.gz", {"reference": "mit-csail-corrected.log.gz"}),
}
PUBLISHED = {  # Kuemmerle relations, translation (m): Cartographer / graph mapping (PUBLISHED_RESULTS.md)
    "intel": "0.0229 / 0.031",
    "aces": "0.0375 / 0.044",
    "mit-csail": "0.0319 / 0.004",
    "freiburg-079": "0.0452 / 0.056",
    "fhw": "0.1078 / 0.143 (local)",
}


def one_run(name: str, odometry: str, seed: int) -> dict[str, Any]:
    file, opts = RUNS[(name, odometry)]
    kw = {k: DATA / v for k, v in opts.items()}
    with tempfile.TemporaryDirectory() as out:
        return run_carmen(DATA / file, Path(out), seed, **kw)  # type: ignore[arg-type]


def table(results: list[tuple[str, str, int, dict[str, Any]]]) -> str:
    rows = [
        "| log | odometry | seed | RPE (m) | RPE (deg) | ATE mean / max (m) | relations (m) | published | "
        "closures accepted / attempted, accepted off the reference | consistency SLAM / ref | wall (s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, odometry, seed, m in results:
        s = m["slam"]
        rel = s.get("relations")
        c = m["map_consistency"]
        ref = "-" if c["reference"] is None else f"{c['reference']:.3f}"
        if c["reference"] is None and c.get("paired") and c["paired"]["reference"] is not None:
            # a reference of some scans only: both trajectories on those scans
            ref += f" ({c['paired']['slam']:.3f} / {c['paired']['reference']:.3f} on its {c['paired']['scans']} scans)"
        rows.append(
            f"| {name} | {odometry} | {seed if odometry == 'synthetic' else '-'} | {s['rpe_trans_m']['mean']:.4f} | "
            f"{s['rpe_rot_deg']['mean']:.3f} | {s['ate_aligned_m']['mean']:.3f} / {s['ate_aligned_m']['max']:.3f} | "
            + (f"{rel['trans_m']['mean']:.4f} +- {rel['trans_m']['std']:.4f} ({rel['used']})" if rel else "-")
            + f" | {PUBLISHED.get(name, '-') if rel else '-'} | {m['loop_closures']} / {m['closure_attempts']}"
            + (f", {chk['accepted_off_reference']} off" if (chk := m.get("closures_against_reference")) else "")
            + " | "
            f"{c['slam']:.3f} / {ref} | {m['wall_time_s']:.1f} |"
        )
    return "\n".join(rows)


class Timers:
    """Wraps callables to accumulate their wall time by name."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total[name] += time.perf_counter() - t0
                self.calls[name] += 1

        return timed


PATCHED = (node_module, loop_module)  # the modules that call the matcher by name


def instrument(slam: SlamNode, timers: Timers) -> list[tuple[Any, str, Any]]:
    """Wrap the matcher, the likelihood field, the graph update and the map update; returns what to restore."""
    saved = []
    for mod in PATCHED:
        for attr, label in (("match", "scan matching (local + loop)"), ("likelihood_field", "likelihood field")):
            saved.append((mod, attr, getattr(mod, attr)))
            setattr(mod, attr, timers.wrap(label, getattr(mod, attr)))
    slam.graph.optimize = timers.wrap("graph update (iSAM2)", slam.graph.optimize)  # type: ignore[method-assign]
    slam._integrate = timers.wrap("map update", slam._integrate)  # type: ignore[method-assign]
    return saved


def report_timers(timers: Timers, keyframes: int) -> None:
    for name, total in timers.total.items():
        print(f"    {name:32s} {1e3 * total / max(keyframes, 1):7.2f} ms per keyframe  ({timers.calls[name]} calls)")


def check_reference(name: str, pairs: int = 300) -> str:
    """How well a log's reference agrees with its own scans: each scan matched against the one before it, both
    placed by the reference, starting from the reference's relative pose; the correction the match makes along
    its best-fixed direction, and in heading (a reference consistent with its scans needs ~1 cm, a few tenths of
    a degree: the matcher's own noise)."""
    import math

    from sarbot.slam.carmen import read_carmen
    from sarbot.slam.matcher import likelihood_field, match

    file = {"mit-csail": "mit-csail-corrected.log.gz"}.get(name, f"{name}-corrected.log.gz")
    log = read_carmen(DATA / file, require_stamps=False)

    def points(k: int) -> np.ndarray:
        s = log.scans[k]
        ok = np.isfinite(s.ranges_m) & (s.ranges_m > 0) & (s.ranges_m < 8.0)
        a, r = s.angles_rad[ok], s.ranges_m[ok]
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)

    xy, th = [], []
    for k in range(0, len(log.scans) - 1, max(1, len(log.scans) // pairs)):
        p0, p1 = points(k), points(k + 1)
        if len(p0) < 60 or len(p1) < 60:
            continue
        prior = log.poses[k + 1]
        field = likelihood_field(log.poses[k].transform_points(p0), (prior.x, prior.y), 8.8, 0.05, 0.05)
        m = match(field, p1, prior, 0.3, 0.1)
        if m.score < 0.5:
            continue
        u = np.linalg.eigh(m.covariance[:2, :2])[1][:, 0]
        xy.append(abs(float(u @ np.array([m.pose.x - prior.x, m.pose.y - prior.y]))))
        th.append(abs(math.degrees(math.remainder(m.pose.theta - prior.theta, 2 * math.pi))))
    return (
        f"| {name} | {len(xy)} | {np.median(xy):.3f} / {np.percentile(xy, 90):.3f} | "
        f"{np.median(th):.2f} / {np.percentile(th, 90):.2f} |"
    )


def profile_log(name: str) -> None:
    """Per-keyframe cost of scan matching, the likelihood fields, the graph and the map on one log."""
    file, opts = RUNS[(name, "synthetic")] if (name, "synthetic") in RUNS else RUNS[(name, "real")]
    inputs = prepare_inputs(DATA / file, **{k: DATA / v for k, v in opts.items() if k != "relations"})  # type: ignore[arg-type]
    slam = SlamNode(LOG_CONFIG, start=inputs.reference[0] or inputs.odometry[0])
    timers = Timers()
    saved = instrument(slam, timers)
    t0 = time.perf_counter()
    for scan, o in zip(inputs.log.scans, inputs.odometry, strict=True):
        slam.process(scan, Odometry(scan.stamp_s, o, 0.0, 0.0))
    wall = time.perf_counter() - t0
    for mod, attr, fn in saved:
        setattr(mod, attr, fn)
    print(f"{name}: {len(inputs.log.scans)} scans, {len(slam.keyframes)} keyframes, wall {wall:.1f} s")
    report_timers(timers, len(slam.keyframes))


def run_sim(seed: int) -> None:
    scn = load_scenario("warehouse")
    robot = MujocoRobot(scn, rng=np.random.default_rng(seed))
    slam = SlamNode(base_T_scan=pose2d_from_se3(robot.base_T_scan))
    drive = ScriptedDrive(WAREHOUSE_LOOP, Pose2D(*scn.robot.start))
    truth: dict[float, Pose2D] = {}
    online: list[float] = []
    odo_err: list[float] = []
    last = [-1.0]
    slam_s = [0.0]

    def tick(_: float) -> None:
        obs = robot.observe()
        if obs.scan is not None and obs.scan_odometry is not None and obs.scan.stamp_s > last[0]:
            last[0] = obs.scan.stamp_s
            t0 = time.perf_counter()
            pose = slam.process(obs.scan, obs.scan_odometry)
            slam_s[0] += time.perf_counter() - t0
            gt = robot.ground_truth().pose
            truth[obs.scan.stamp_s] = gt
            online.append(pose.distance_to(gt))
            odo_err.append(obs.scan_odometry.pose.distance_to(gt))

    termination = drive.run(robot, 900.0, tick)
    final = [p.distance_to(truth[kf.stamp_s]) for p, kf in zip(slam.keyframe_poses(), slam.keyframes, strict=True)]
    path = path_length_m(list(truth.values()))
    print(
        f"sim warehouse loop (seed {seed}, {termination}, {robot.time_s:.0f} s sim, {path:.1f} m): "
        f"{slam.scans_processed} scans, {len(slam.keyframes)} keyframes, {slam.loop_closures} loop closures, "
        f"SLAM {1e3 * slam_s[0] / slam.scans_processed:.2f} ms per scan"
    )
    print(f"    final trajectory error  mean {np.mean(final):.4f} m, max {np.max(final):.4f} m  (target 0.02 / 0.05)")
    print(f"    online pose error       mean {np.mean(online):.4f} m, max {np.max(online):.4f} m")
    print(f"    wheel odometry error    mean {np.mean(odo_err):.4f} m, max {np.max(odo_err):.4f} m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = sorted({n for n, _ in RUNS})
    ap.add_argument("--logs", nargs="*", default=["all"], help=f"all, or some of {', '.join(names)}")
    ap.add_argument("--seeds", type=int, default=1, help="seeds 1..N of the synthetic odometry")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--sim", action="store_true", help="also drive the simulated warehouse loop")
    ap.add_argument("--sim-seed", type=int, default=1)
    ap.add_argument("--profile", default=None, help="per-keyframe cost on this log")
    ap.add_argument("--check-references", action="store_true", help="each reference against its own scans")
    args = ap.parse_args()
    if args.sim:
        run_sim(args.sim_seed)
    if args.profile:
        profile_log(args.profile)
    wanted = names if "all" in args.logs else args.logs
    if not wanted:
        return
    if not DATA.is_dir():
        print(f"skipped: {DATA} not found (../shared/data/carmen)")
        return
    jobs = [
        (n, o, seed)
        for (n, o) in RUNS
        if n in wanted
        for seed in (range(1, args.seeds + 1) if o == "synthetic" else [1])
    ]
    if args.check_references:
        print("| reference | scan pairs | correction median / p90 (m) | heading median / p90 (deg) |")
        print("| --- | --- | --- | --- |")
        for name in wanted:
            print(check_reference(name))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        futures = [pool.submit(one_run, *j) for j in jobs]
        results = [(*j, f.result()) for j, f in zip(jobs, futures, strict=True)]
    print(table(results))
    print(f"{len(jobs)} runs in {time.perf_counter() - t0:.0f} s with {args.jobs} jobs")


if __name__ == "__main__":
    main()
