"""SLAM on a recorded Carmen log: pair the scans with odometry (synthetic, seeded; the log's own raw odometry; or
a separate odometry file) and with a reference trajectory (the log's corrected poses, or a separate corrected
log paired by stamp or by ranges), run :class:`SlamNode`, and write the trajectory, the map, the pose graph,
``closures.csv``, ``error.png`` and ``metrics.json``: relative pose error over consecutive keyframes, ATE after
rigid alignment over every paired scan, the Kuemmerle et al. (2009) relation errors when a relations file is
given, and the map consistency of the scans under the estimated (and reference) poses.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sarbot.core.atomic import atomic_write_json, atomic_write_text
from sarbot.core.grid import write_map
from sarbot.core.messages import Odometry
from sarbot.core.trajectory import write_tum
from sarbot.core.transforms import Pose2D
from sarbot.slam.carmen import CarmenFormatError, CarmenLog, OdometryNoise, read_carmen, synthesize_odometry
from sarbot.slam.config import WHEEL_ODOMETRY, SlamConfig
from sarbot.slam.grid_map import LogOddsMap
from sarbot.slam.loop_closure import ClosureAttempt
from sarbot.slam.metrics import align_rigid, map_consistency, position_errors, rpe, stats
from sarbot.slam.node import SlamNode
from sarbot.slam.references import pair_scans, read_odometry_json, read_relations, relation_errors
from sarbot.viz.maps import draw_path, grid_image, save_png

OdometryMode = Literal["auto", "synthetic", "log"]

# the recorded logs' odometry has no gyro: the one SLAM configuration, described for wheel odometry
LOG_CONFIG = SlamConfig(**WHEEL_ODOMETRY)


@dataclass
class LogInputs:
    """A log's scans with the odometry SLAM runs on and the reference poses it is measured against."""

    log: CarmenLog
    odometry: list[Pose2D]
    reference: list[Pose2D | None]  # per scan; None where no reference pose pairs with the scan
    relation_stamps_s: np.ndarray  # per scan, the stamp relations name it by
    odometry_info: dict[str, Any] = field(default_factory=dict)
    reference_info: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _ranges(log: CarmenLog) -> list[np.ndarray]:
    return [s.ranges_m for s in log.scans]


def prepare_inputs(
    path: Path,
    odometry: OdometryMode = "auto",
    odometry_file: Path | None = None,
    reference: Path | None = None,
    seed: int = 1,
    noise: OdometryNoise | None = None,
) -> LogInputs:
    """Read the log and pair it with its odometry and reference. ``auto``: the log's own poses are odometry when
    the reference comes from elsewhere (``reference``), an ``odometry_file`` supplies it when given, and the
    odometry is synthesized from the log's (corrected) poses otherwise."""
    log = read_carmen(path)
    if len(log.scans) < 2:
        raise CarmenFormatError(f"{path}: a single scan: nothing to map")
    if odometry_file is not None and odometry == "synthetic":
        raise CarmenFormatError("--odometry synthetic and --odometry-file exclude each other")
    if odometry == "auto":
        odometry = "log" if (odometry_file is not None or reference is not None) else "synthetic"
    n = len(log.scans)
    stamps = log.stamps_s
    inputs = LogInputs(log, [], [None] * n, stamps.copy())
    if reference is not None:
        ref_log = read_carmen(reference, require_stamps=False)
        pairing = pair_scans(stamps, _ranges(log), ref_log.stamps_s, _ranges(ref_log))
        inputs.reference = [ref_log.poses[j] if j >= 0 else None for j in pairing.index]
        inputs.reference_info = {
            "source": reference.name,
            "paired": pairing.matched,
            "of": n,
            "reference_poses": len(ref_log.poses),
            "method": pairing.method,
        }
        if pairing.matched == 0:
            raise CarmenFormatError(f"{reference}: none of its scans pairs with a scan of {path.name}")
    elif odometry == "log" and odometry_file is None:
        inputs.reference_info = {"source": None, "paired": 0, "of": n, "method": None}
        inputs.warnings.append("no reference trajectory (give --reference): no error figures")
    else:
        inputs.reference = list(log.poses)
        inputs.reference_info = {"source": f"{path.name} (its poses)", "paired": n, "of": n, "method": "same scans"}
    if odometry == "synthetic":
        inputs.odometry = synthesize_odometry(log.poses, noise or OdometryNoise(), np.random.default_rng(seed))
        inputs.odometry_info = {"source": "synthetic", "seed": seed, "paired": n}
    elif odometry_file is not None:
        odo = read_odometry_json(odometry_file)
        pairing = pair_scans(stamps, _ranges(log), odo.stamps_s, odo.ranges_m)
        keep = pairing.index >= 0
        if not keep.any():
            raise CarmenFormatError(f"{odometry_file}: none of its scans pairs with a scan of {path.name}")
        if not keep.all():
            inputs.warnings.append(f"{int(np.count_nonzero(~keep))} scans without odometry in {odometry_file.name}")
        _keep_scans(inputs, keep)
        idx = pairing.index[keep]
        inputs.odometry = [odo.poses[j] for j in idx]
        inputs.relation_stamps_s = odo.stamps_s[idx]
        inputs.odometry_info = {"source": odometry_file.name, "paired": int(keep.sum()), "method": pairing.method}
    else:
        inputs.odometry = list(log.poses)
        inputs.odometry_info = {"source": f"{path.name} (its poses)", "paired": n}
    # scans left out for want of odometry are left out of the reference's count too
    inputs.reference_info["paired"] = sum(r is not None for r in inputs.reference)
    inputs.reference_info["of"] = len(log.scans)
    return inputs


def _keep_scans(inputs: LogInputs, keep: np.ndarray) -> None:
    log = inputs.log
    log.scans = [s for s, k in zip(log.scans, keep, strict=True) if k]
    log.poses = [p for p, k in zip(log.poses, keep, strict=True) if k]
    inputs.reference = [r for r, k in zip(inputs.reference, keep, strict=True) if k]
    inputs.relation_stamps_s = inputs.relation_stamps_s[keep]


def run_carmen(
    path: str | Path,
    out_dir: Path,
    seed: int = 1,
    config: SlamConfig | None = None,
    noise: OdometryNoise | None = None,
    on_progress: Callable[[int, int], None] | None = None,
    odometry: OdometryMode = "auto",
    odometry_file: Path | None = None,
    reference: Path | None = None,
    relations: Path | None = None,
) -> dict[str, Any]:
    """Run SLAM on a Carmen log and write ``out_dir``; returns the metrics."""
    wall0 = time.perf_counter()
    path = Path(path)
    inputs = prepare_inputs(path, odometry, odometry_file, reference, seed, noise)
    rels = read_relations(relations) if relations is not None else None
    log = inputs.log
    start = inputs.reference[0] or inputs.odometry[0]
    slam = SlamNode(config or LOG_CONFIG, start=start)
    anchors = []
    kf_scan: dict[int, int] = {}
    for k, (scan, o) in enumerate(zip(log.scans, inputs.odometry, strict=True)):
        before = len(slam.keyframes)
        pose = slam.process(scan, Odometry(scan.stamp_s, o, 0.0, 0.0))
        if len(slam.keyframes) > before:
            kf_scan[before] = k
        anchors.append(slam.anchor(pose))
        if on_progress is not None and (k % 50 == 0 or k == len(log.scans) - 1):
            on_progress(k + 1, len(log.scans))
    slam.map(fresh=True)
    run_s = time.perf_counter() - wall0
    kf_poses = slam.keyframe_poses()
    est: list[Pose2D] = [kf_poses[a.keyframe].compose(a.offset) if a else start for a in anchors]
    metrics = _metrics(path, inputs, slam, est, kf_scan, rels, relations, seed, run_s, noise or OdometryNoise())
    metrics["map_consistency"] = _consistency(inputs, slam, est)
    errors = reference_errors(slam.loops.attempts, inputs, kf_scan)
    metrics["closures_against_reference"] = _closures_against_reference(slam.loops.attempts, errors)
    _write_outputs(out_dir, inputs, slam, est, kf_scan, metrics, errors)
    return metrics


def _metrics(
    path: Path,
    inputs: LogInputs,
    slam: SlamNode,
    est: list[Pose2D],
    kf_scan: dict[int, int],
    rels: list[Any] | None,
    relations: Path | None,
    seed: int,
    run_s: float,
    noise: OdometryNoise,
) -> dict[str, Any]:
    log = inputs.log
    reasons = Counter(a.reason or a.outcome for a in slam.loops.attempts if a.outcome != "accepted")
    metrics: dict[str, Any] = {
        "log": path.name,
        "seed": seed,
        "scans": len(log.scans),
        "malformed_lines": log.malformed_lines,
        "stamp_glitches": log.stamp_glitches,
        "keyframes": len(slam.keyframes),
        "loop_closures": slam.loop_closures,
        "rejected_closures": slam.rejected_closures,
        "closure_attempts": len(slam.loops.attempts),
        "closures_not_accepted": dict(sorted(reasons.items())),
        "mean_match_score": round(slam.mean_match_score, 4),
        "wall_time_s": round(run_s, 2),
        "odometry": inputs.odometry_info,
        "reference": inputs.reference_info,
        "warnings": inputs.warnings,
    }
    if inputs.odometry_info.get("source") == "synthetic":
        metrics["odometry_noise"] = {
            "trans_frac": noise.trans_frac,
            "rot_frac": noise.rot_frac,
            "rot_per_m": noise.rot_per_m,
        }
    paired = [k for k, r in enumerate(inputs.reference) if r is not None]
    kf_paired = [k for k in (kf_scan[i] for i in range(len(slam.keyframes))) if inputs.reference[k] is not None]
    for name, poses in (("slam", est), ("odometry_only", inputs.odometry)):
        ref = [inputs.reference[k] for k in paired]
        block: dict[str, Any] = {}
        if len(paired) >= 2:
            block["ate_aligned_m"] = stats(position_errors([poses[k] for k in paired], ref)).as_dict()  # type: ignore[arg-type]
        if len(kf_paired) >= 2:
            t, r = rpe([poses[k] for k in kf_paired], [inputs.reference[k] for k in kf_paired])  # type: ignore[misc]
            block["rpe_trans_m"], block["rpe_rot_deg"] = t.as_dict(), r.as_dict()
        if rels is not None:
            te, re = relation_errors(rels, inputs.relation_stamps_s, poses)
            block["relations"] = {
                "file": relations.name if relations else None,
                "used": int(te.size),
                "of": len(rels),
                "trans_m": stats(te).as_dict(),
                "rot_deg": stats(np.degrees(re)).as_dict(),
            }
        metrics[name] = block
    return metrics


def _consistency(inputs: LogInputs, slam: SlamNode, est: list[Pose2D]) -> dict[str, Any]:
    """How well the scans agree with the map their poses build, for the SLAM's poses and the reference's; where
    the reference pairs with only some scans, also both on those scans alone (``paired``: a like-for-like
    comparison of the two trajectories there)."""
    every = list(range(len(inputs.log.scans)))
    out: dict[str, Any] = _consistency_of(inputs, slam, {"slam": est, "reference": inputs.reference}, every)
    paired = [k for k, r in enumerate(inputs.reference) if r is not None]
    if 2 <= len(paired) < len(every):
        block = _consistency_of(inputs, slam, {"slam": est, "reference": inputs.reference}, paired)
        out["paired"] = {**block, "scans": len(paired)}
    return out


def _consistency_of(
    inputs: LogInputs, slam: SlamNode, trajectories: dict[str, Sequence[Pose2D | None]], scan_ids: list[int]
) -> dict[str, float | None]:
    cfg = slam.config
    scans = inputs.log.scans
    out: dict[str, float | None] = {}
    for name, poses in trajectories.items():
        if any(poses[k] is None for k in scan_ids):
            out[name] = None
            continue
        step = max(1, len(scan_ids) // 1500)  # a large log: every n-th scan is enough for the fraction
        sel = scan_ids[::step]
        angles = [scans[k].angles_rad for k in sel]
        ranges = [scans[k].ranges_m for k in sel]
        sensors = [poses[k] for k in sel]
        m = LogOddsMap(cfg.resolution_m)
        for s, a, r in zip(sensors, angles, ranges, strict=True):
            m.integrate(s, a, r, cfg.max_range_m, cfg.free_range_m, cfg.no_return)  # type: ignore[arg-type]
        value = map_consistency(m.to_grid(), sensors, angles, ranges, cfg.max_range_m)  # type: ignore[arg-type]
        out[name] = None if math.isnan(value) else round(value, 4)
    return out


# an attempt is off the reference when its relative pose is farther from the reference's than this (m, degrees):
# ten and five times the references' own scan-to-scan noise (benchmarks/slam.py --check-references)
REFERENCE_TOLERANCE = (0.15, 1.5)


def reference_errors(
    attempts: list[ClosureAttempt], inputs: LogInputs, kf_scan: dict[int, int]
) -> list[tuple[float, float] | None]:
    """Each closure attempt's match against the reference: the distance (m) and heading difference (degrees)
    between the relative pose the match measured and the reference's relative pose of the two keyframes' scans;
    None where the attempt has no match or a keyframe no reference pose."""
    out: list[tuple[float, float] | None] = []
    for a in attempts:
        ri, rk = inputs.reference[kf_scan[a.candidate]], inputs.reference[kf_scan[a.keyframe]]
        if a.measured is None or ri is None or rk is None:
            out.append(None)
            continue
        truth = ri.between(rk)
        e = (a.measured.x - truth.x, a.measured.y - truth.y)
        out.append((math.hypot(*e), math.degrees(abs(math.remainder(a.measured.theta - truth.theta, 2 * math.pi)))))
    return out


def _closures_against_reference(
    attempts: list[ClosureAttempt], errors: list[tuple[float, float] | None]
) -> dict[str, Any] | None:
    checked = [(a, e) for a, e in zip(attempts, errors, strict=True) if e is not None]
    if not checked:
        return None
    rows = [
        (a.outcome == "accepted", e[0] <= REFERENCE_TOLERANCE[0] and e[1] <= REFERENCE_TOLERANCE[1]) for a, e in checked
    ]
    return {
        "checked": len(checked),
        "tolerance_m_deg": list(REFERENCE_TOLERANCE),
        "accepted": sum(acc for acc, _ in rows),
        "accepted_off_reference": sum(acc and not true for acc, true in rows),
        "true_not_accepted": sum(true and not acc for acc, true in rows),
    }


def _closures_csv(attempts: list[ClosureAttempt], errors: list[tuple[float, float] | None]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*ClosureAttempt.FIELDS, "reference_error_m", "reference_error_deg"])
    for a, e in zip(attempts, errors, strict=True):
        w.writerow([*a.row(), *(("", "") if e is None else (f"{e[0]:.4f}", f"{e[1]:.3f}"))])
    return buf.getvalue()


def _error_figure(out: Path, inputs: LogInputs, est: list[Pose2D], slam: SlamNode) -> None:
    """Position error along the path (after alignment) for SLAM and odometry, accepted closures marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sarbot.viz.maps import save_figure

    paired = [k for k, r in enumerate(inputs.reference) if r is not None]
    if len(paired) < 2:
        return
    ref = [r for r in inputs.reference if r is not None]
    dist = np.concatenate([[0.0], np.cumsum([a.distance_to(b) for a, b in itertools.pairwise(ref)])])
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for name, poses, color in (("SLAM", est, "tab:red"), ("odometry", inputs.odometry, "tab:gray")):
        e = np.maximum(position_errors([poses[k] for k in paired], ref), 1e-3)  # a log axis: 1 mm floor
        ax.plot(dist, e, color=color, lw=1, label=f"{name} (mean {e.mean():.3f} m, max {e.max():.3f} m)")
    stamp_to_dist = dict(zip((inputs.log.scans[k].stamp_s for k in paired), dist, strict=True))
    first = True
    for a in slam.loops.attempts:
        if a.outcome == "accepted" and a.stamp_s in stamp_to_dist:
            ax.axvline(
                stamp_to_dist[a.stamp_s], color="tab:green", lw=0.5, alpha=0.5, label="closure" if first else None
            )
            first = False
    ax.set_yscale("log")
    ax.set_xlabel("distance along the reference path (m)")
    ax.set_ylabel("position error after alignment (m)")
    ax.set_title(inputs.log.path.name)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    save_figure(fig, out)
    plt.close(fig)


def _write_outputs(
    out_dir: Path,
    inputs: LogInputs,
    slam: SlamNode,
    est: list[Pose2D],
    kf_scan: dict[int, int],
    metrics: dict[str, Any],
    closure_errors: list[tuple[float, float] | None],
) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    scans = inputs.log.scans
    kf_k = [kf_scan[i] for i in range(len(slam.keyframes))]
    stamps = [scans[k].stamp_s for k in kf_k]
    kf_est = [est[k] for k in kf_k]
    write_tum(out_dir / "trajectory.tum", stamps, kf_est)
    write_tum(out_dir / "odometry.tum", stamps, [inputs.odometry[k] for k in kf_k])
    paired = [k for k in kf_k if inputs.reference[k] is not None]
    write_tum(out_dir / "reference.tum", [scans[k].stamp_s for k in paired], [inputs.reference[k] for k in paired])  # type: ignore[misc]
    grid = slam.map(fresh=True)
    write_map(grid, out_dir / "map.pgm")
    img = grid_image(grid, scale=1)
    paired_all = [k for k, p in enumerate(inputs.reference) if p is not None]
    if len(paired_all) >= 2:
        # the reference in the map's frame (rigidly aligned to the estimate: a log's reference may have its own)
        ref_xy = np.array([(inputs.reference[k].x, inputs.reference[k].y) for k in paired_all])  # type: ignore[union-attr]
        est_xy = np.array([(est[k].x, est[k].y) for k in paired_all])
        R, t = align_rigid(ref_xy, est_xy)
        draw_path(img, grid, 1, ref_xy @ R.T + t, (40, 170, 40), 1)
    draw_path(img, grid, 1, [(p.x, p.y) for p in kf_est], (220, 40, 40), 1)
    save_png(out_dir / "map.png", img)
    slam.graph.write_g2o(out_dir / "graph.g2o")
    atomic_write_text(out_dir / "closures.csv", _closures_csv(slam.loops.attempts, closure_errors))
    _error_figure(out_dir / "error.png", inputs, est, slam)
    atomic_write_json(out_dir / "metrics.json", metrics)
