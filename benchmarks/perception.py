"""Perception benchmark: per-frame cost of the detectors at 640 x 480, and localization error tables.

1. Cost: HSV victims, HSV fire, YOLOv8n (ONNX Runtime at the model's input size, 1 and 2 threads) on rendered
   warehouse frames (target <= 40 ms on 2 cores).
2. Localization (warehouse, robot placed by the simulator): single-view error by range (1-3 m) and off-axis angle
   (-25..25 degrees, as far as the object stays whole in view), for a victim and the fire, with the depth and
   the LiDAR range; and the fused error over the first N = 1..6 views.
3. ``--fire-sweep SCENARIO...``: single views of each fire from all round it (1.2-3.5 m, every 10 degrees,
   -20 / 0 / +20 degrees off-axis), the fire's centre from the front plus half the visible width against the
   square fitted to its faces (``perception.fire_box_fit``): mean / median / p90 / max error over whole views
   and over cut ones (some 3 minutes per scenario).
4. ``--drives N``: the two scripted warehouse drives past both victims (``sarbot.runners.drive_check``: along the
   walls and across the open middle) with robots 1..N (each its own sensor-noise and gyro-bias draw): each
   victim's error with the SLAM pose and with the true pose (some 15 s per drive).
5. ``--smoke-scores SCENARIO...``: the detector's smoke boxes over a grid of camera poses (1 m apart, 8 headings)
   in each scenario (a name or a YAML path), each counted true when a smoke column's angular span overlaps it:
   how many true and false boxes each score threshold keeps (some 2 minutes per scenario).
6. ``--fire-colour SCENARIO...``: the detector's fire boxes over the same grid, true where the camera's
   segmentation shows a fire in the box: how many true and false boxes each minimum of flame-coloured pixels in
   the box (``perception.fire_min_colour_px``) keeps.

Run: ``.venv/bin/python benchmarks/perception.py [--detector yolo|hsv] [--repeat 30] [--fire-sweep warehouse hall
office] [--drives 12] [--smoke-scores office hall b1.yaml] [--fire-colour warehouse hall b11.yaml]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Iterator

import numpy as np

from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.perception.detectors import detect_fire_hsv, detect_victims, fire_mask
from sarbot.perception.fusion import HazardTracker
from sarbot.perception.node import PerceptionNode, PerceptionParams
from sarbot.perception.yolo import YoloDetector
from sarbot.runners.drive_check import WAREHOUSE_DRIVES, drive_with_perception
from sarbot.sim.backend import MujocoRobot
from sarbot.world.scenario import load_scenario

TARGETS = {"victim": ((-5.0, 5.0), 135.0, 22.0), "fire": ((5.0, 3.0), 0.0, 12.0)}


def timing(robot: MujocoRobot, repeat: int) -> None:
    frames = []
    for pose in (Pose2D(3.0, 3.0, 0.0), Pose2D(-3.5, 3.5, 2.36), Pose2D(0.0, 0.0, 0.0)):
        robot.reset(pose)
        frames.append(robot.capture()[0].rgb)
    rows = [
        ("HSV victims", lambda f: detect_victims(f)),
        ("HSV fire", lambda f: detect_fire_hsv(f)),
    ]
    for threads in (1, 2):
        det = YoloDetector(threads=threads)
        rows.append((f"YOLOv8n {det.imgsz} px, {threads} thread{'s' if threads > 1 else ''}", det.detect))
    print("| detector (640 x 480 frame) | ms per frame (median) |")
    print("| --- | --- |")
    for name, fn in rows:
        for f in frames:
            fn(f)  # warm up
        ts = []
        for k in range(repeat):
            f = frames[k % len(frames)]
            t0 = time.perf_counter()
            fn(f)
            ts.append(1000 * (time.perf_counter() - t0))
        print(f"| {name} | {statistics.median(ts):.1f} |")


def localization(robot: MujocoRobot, detector: str) -> None:
    print("\n| object | range source | range (m) | off-axis (deg) | single-view error (cm) |")
    print("| --- | --- | --- | --- | --- |")
    fused_rows = []
    for kind, (target, approach, max_off) in TARGETS.items():
        for source in ("depth", "lidar"):
            node = PerceptionNode(
                PerceptionParams(range_source=source, min_views=1, fire_detector=detector),
                robot.base_T_camera,
                pose2d_from_se3(robot.base_T_scan),
            )
            tracker = HazardTracker(min_views=1)
            fused = []
            for dist in (1.0, 2.0, 3.0):
                for off in np.linspace(-max_off, max_off, 5):
                    a = math.radians(approach)
                    pose = Pose2D(target[0] - dist * math.cos(a), target[1] - dist * math.sin(a), a + math.radians(off))
                    robot.reset(pose)
                    image, depth = robot.capture()
                    placed = node.analyse(image, depth, pose, robot.observe().scan).placed
                    ev = [(e, whole, cut) for d, e, whole, cut in placed if d.kind == kind]
                    if not ev:
                        print(f"| {kind} | {source} | {dist:.0f} | {off:+.0f} | not detected |")
                        continue
                    e, whole, cut = ev[0]
                    err = math.hypot(e.x_m - target[0], e.y_m - target[1])
                    note = " (lead: cut or close-up)" if cut else ("" if whole else " (partial)")
                    print(f"| {kind} | {source} | {dist:.0f} | {off:+.0f} | {100 * err:.1f}{note} |")
                    tracker.add(e, whole=whole, cut=cut)  # flagged as in a mission: leads give way
                    hx, hy = tracker.tracks[0].position(robust=True)
                    fused.append(math.hypot(hx - target[0], hy - target[1]))
            fused_rows.append((kind, source, fused))
    print("\n| object | range source | fused error after 1..6 views (cm), 1 m views first | all views |")
    print("| --- | --- | --- | --- |")
    for kind, source, f in fused_rows:
        print(f"| {kind} | {source} | {' / '.join(f'{100 * v:.1f}' for v in f[:6])} | {100 * f[-1]:.1f} |")


def fire_sweep(name: str) -> None:
    scn = load_scenario(name)
    robot = MujocoRobot(scn, rng=np.random.default_rng(0))
    nodes = {
        fit: PerceptionNode(
            PerceptionParams(min_views=1, fire_box_fit=fit), robot.base_T_camera, pose2d_from_se3(robot.base_T_scan)
        )
        for fit in (False, True)
    }
    rows: list[tuple[bool, float, float]] = []  # (whole, error without the fit, with it)
    for f in scn.fires:
        fx, fy = f.center
        for dist in (1.2, 1.6, 2.0, 2.5, 3.0, 3.5):
            for ang in range(0, 360, 10):
                for off in (-20, 0, 20):
                    a = math.radians(ang)
                    pose = Pose2D(fx - dist * math.cos(a), fy - dist * math.sin(a), a + math.radians(off))
                    robot.reset(pose)  # a pose inside a wall sees no fire and adds no row
                    image, depth = robot.capture()
                    scan = robot.observe().scan
                    got: dict[bool, tuple[float, bool]] = {}
                    for fit, node in nodes.items():
                        for d, e, whole, _ in node.analyse(image, depth, pose, scan).placed:
                            err = math.hypot(e.x_m - fx, e.y_m - fy)
                            if d.kind == "fire" and err < 1.0:
                                got[fit] = (err, whole)
                    if len(got) == 2:
                        rows.append((got[True][1], got[False][0], got[True][0]))
    robot.close()
    for whole in (True, False):
        sel = [r for r in rows if r[0] == whole]
        if not sel:
            continue
        cells = []
        for k in (1, 2):
            e = 100 * np.array([r[k] for r in sel])
            cells.append(f"{e.mean():.2f} / {np.median(e):.2f} / {np.percentile(e, 90):.2f} / {e.max():.1f}")
        print(f"| {name} | {'whole' if whole else 'cut'} | {len(sel)} | {cells[0]} | {cells[1]} |")


def pose_grid(robot: MujocoRobot) -> Iterator[tuple[float, float, float]]:
    """Teleports the robot over a grid of poses in its scenario (1 m apart, 8 headings, 0.3 m clear of anything
    solid) and yields each (x, y, yaw)."""
    from sarbot.world.geometry import scenario_shapes

    scn = robot.scenario
    solid = [s for s in scenario_shapes(scn) if s.solid]
    hx, hy = scn.size[0] / 2 - 0.6, scn.size[1] / 2 - 0.6
    for x in np.arange(-hx, hx, 1.0):
        for y in np.arange(-hy, hy, 1.0):
            if min(s.distance(x, y) for s in solid) < 0.3:
                continue
            for yaw in np.arange(0.0, 2 * math.pi, math.pi / 4):
                robot.teleport(Pose2D(float(x), float(y), float(yaw)))
                yield float(x), float(y), float(yaw)


def smoke_scores(names: list[str]) -> None:
    det = YoloDetector(conf_threshold=0.2)
    scores: dict[bool, list[float]] = {True: [], False: []}
    for name in names:
        scn = load_scenario(name)
        robot = MujocoRobot(scn, rng=np.random.default_rng(0))
        off = robot.base_T_camera[:2, 3]
        for x, y, yaw in pose_grid(robot):
            image, _ = robot.capture()
            f = (image.rgb.shape[1] / 2) / math.tan(image.hfov_rad / 2)
            cx = x + off[0] * math.cos(yaw) - off[1] * math.sin(yaw)
            cy = y + off[0] * math.sin(yaw) + off[1] * math.cos(yaw)
            for d in det.detect(image.rgb):
                if d.kind != "smoke":
                    continue
                left = math.atan((image.rgb.shape[1] / 2 - d.box_px[0]) / f)  # bearing of the box's edges
                right = math.atan((image.rgb.shape[1] / 2 - d.box_px[2]) / f)
                true = False
                for sm in scn.smoke:
                    b = math.remainder(math.atan2(sm.center[1] - cy, sm.center[0] - cx) - yaw, 2 * math.pi)
                    r = max(math.hypot(sm.center[0] - cx, sm.center[1] - cy), 1e-6)
                    half = math.asin(min(1.0, sm.radius / r))
                    true |= b + half >= right - 0.05 and b - half <= left + 0.05
                scores[true].append(d.score)
        robot.close()
        print(f"{name}: {len(scores[True])} true and {len(scores[False])} false smoke boxes so far", flush=True)
    t, fl = np.array(scores[True]), np.array(scores[False])
    print("| smoke threshold | true boxes kept | false boxes kept |")
    print("| --- | --- | --- |")
    for th in (0.35, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7):
        print(f"| {th:.2f} | {(t >= th).sum()} of {len(t)} | {(fl >= th).sum()} of {len(fl)} |")


def fire_colour(names: list[str]) -> None:
    """The learned fire boxes over the pose grid, each counted true when the camera's segmentation puts a fire's
    geom (box or flame) in it, with the flame-coloured pixels (the HSV rule's mask) inside it: how many true and
    false boxes each minimum of colour support keeps, at the detector's fire threshold."""
    det = YoloDetector(conf_threshold=0.2)
    rows: dict[bool, list[tuple[float, int]]] = {True: [], False: []}  # (score, flame pixels in the box)
    for name in names:
        robot = MujocoRobot(load_scenario(name), rng=np.random.default_rng(0))
        geoms = [robot.model.geom(g).name or "" for g in range(robot.model.ngeom)]
        fire_ids = np.array([g for g, n in enumerate(geoms) if n.startswith("fire_")])
        smoke = [g for g, n in enumerate(geoms) if n.startswith("smoke_")]
        rgba = robot.model.geom_rgba.copy()
        for _ in pose_grid(robot):
            image, _ = robot.capture()
            boxes = [d for d in det.detect(image.rgb) if d.kind == "fire"]
            if not boxes:
                continue
            robot.model.geom_rgba[smoke, 3] = 0.0  # the segmentation sees the fire behind its smoke
            seg, colour = robot.segmentation(), fire_mask(image.rgb) > 0
            robot.model.geom_rgba[:] = rgba
            for d in boxes:
                x0, y0, x1, y1 = d.box_px
                true = bool(np.isin(seg[y0:y1, x0:x1], fire_ids).any())
                rows[true].append((d.score, int(colour[y0:y1, x0:x1].sum())))
        robot.close()
        print(f"{name}: {len(rows[True])} true and {len(rows[False])} false fire boxes so far", flush=True)
    th = YoloDetector().conf_threshold
    print(f"| flame pixels in the box at least | true boxes kept (score >= {th}) | false boxes kept |")
    print("| --- | --- | --- |")
    for need in (0, 1, 10, 30, 100):
        kept = [sum(1 for sc, n in rows[t] if sc >= th and n >= need) for t in (True, False)]
        total = [sum(1 for sc, _ in rows[t] if sc >= th) for t in (True, False)]
        print(f"| {need} | {kept[0]} of {total[0]} | {kept[1]} of {total[1]} |")


def drives(robots: int) -> None:
    scn = load_scenario("warehouse")
    truth = [c.center for c in scn.victims]
    print("| drive | robot | sim s | victims reported | SLAM pose: error per victim (cm) | true pose (cm) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, route in WAREHOUSE_DRIVES.items():
        worst = []
        for robot in range(1, robots + 1):
            r = drive_with_perception(scn, route, np.random.default_rng(robot))
            slam, true = r.errors_m("victim", truth), r.errors_m("victim", truth, true_pose=True)
            n = sum(h.kind == "victim" for h in r.hazards)
            cells = [" / ".join(f"{100 * e:.1f}" for e in errs) for errs in (slam, true)]
            print(f"| {name} | {robot} | {r.duration_s:.0f} | {n} | {cells[0]} | {cells[1]} |", flush=True)
            worst.append(max(slam))
        print(f"| {name} | worst | | | {100 * max(worst):.1f} (mean of worst {100 * statistics.mean(worst):.1f}) | |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--detector", default="yolo", choices=["yolo", "hsv"])
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--fire-sweep", nargs="*", default=None, metavar="SCENARIO")
    ap.add_argument("--drives", type=int, default=0, metavar="N", help="scripted drives with robots 1..N")
    ap.add_argument("--smoke-scores", nargs="+", default=None, metavar="SCENARIO")
    ap.add_argument("--fire-colour", nargs="+", default=None, metavar="SCENARIO")
    args = ap.parse_args()
    if args.fire_colour:
        fire_colour(args.fire_colour)
        return
    if args.smoke_scores:
        smoke_scores(args.smoke_scores)
        return
    if args.drives:
        drives(args.drives)
        return
    if args.fire_sweep is not None:
        print("| scenario | views | n | front + half width: mean / median / p90 / max (cm) | square fit: same |")
        print("| --- | --- | --- | --- | --- |")
        for name in args.fire_sweep or ["warehouse", "hall", "office"]:
            fire_sweep(name)
        return
    robot = MujocoRobot(load_scenario("warehouse"), rng=np.random.default_rng(1))
    timing(robot, args.repeat)
    localization(robot, args.detector)
    robot.close()


if __name__ == "__main__":
    main()
