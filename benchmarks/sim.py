"""Simulator benchmark: physics steps per second, LiDAR scan time, camera frame time (RGB, depth), and
the real-time factor of the bare simulator with LiDAR at 5 Hz, and with the RGB-D camera at 5 Hz as well.

Targets on 2 cores: LiDAR only >= 50x real time; LiDAR + RGB-D at 5 Hz >= 10x.
Run: ``.venv/bin/python benchmarks/sim.py [--scenario warehouse] [--seconds 60]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from sarbot.core.messages import Twist
from sarbot.sim.backend import MujocoRobot
from sarbot.world.scenario import load_scenario


def timed(fn: object, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def drive(robot: MujocoRobot, seconds: float, camera_hz: float) -> float:
    """Wall seconds to simulate ``seconds`` of a slow arc, capturing RGB-D at ``camera_hz`` (0: never)."""
    robot.command(Twist(0.2, 0.15))
    period = 1.0 / camera_hz if camera_hz > 0 else None
    t0 = time.perf_counter()
    step = 0.2 if period is None else period
    while robot.time_s < seconds - 1e-9:
        robot.advance(step)
        if period is not None:
            robot.capture()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="warehouse")
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    scn = load_scenario(args.scenario)
    robot = MujocoRobot(scn, rng=np.random.default_rng(0))

    n = 20000
    t0 = time.perf_counter()
    mujoco.mj_step(robot.model, robot.data, nstep=n)
    sps = n / (time.perf_counter() - t0)
    robot.reset(robot.ground_truth().pose)

    scan_ms = timed(robot._take_scan, 500)
    robot.capture()  # create the renderer outside the timing
    cam = robot._camera
    assert cam is not None
    rgb_ms = timed(lambda: cam.rgb(robot.data), 30)
    rgbd_ms = timed(lambda: cam.rgbd(robot.data), 30)

    robot.reset(robot.ground_truth().pose)
    wall_lidar = drive(robot, args.seconds, 0.0)
    robot.reset(robot.ground_truth().pose)
    wall_rgbd = drive(robot, args.seconds, 5.0)
    robot.close()

    print(f"scenario {args.scenario}, MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ['MUJOCO_GL']}")
    print(f"physics steps per second (bare mj_step):  {sps:12,.0f}   ({sps / 1000:.0f}x real time at 1 kHz)")
    print(f"LiDAR scan (360 beams, mj_multiRay):       {statistics.median(scan_ms):8.3f} ms median")
    print(f"camera RGB 640x480:                        {statistics.median(rgb_ms):8.2f} ms median")
    print(f"camera RGB + aligned depth (one pass):     {statistics.median(rgbd_ms):8.2f} ms median")
    print(f"real-time factor, LiDAR 5 Hz:              {args.seconds / wall_lidar:8.1f}x   (target >= 50x)")
    print(f"real-time factor, LiDAR + RGB-D 5 Hz:      {args.seconds / wall_rgbd:8.1f}x   (target >= 10x)")


if __name__ == "__main__":
    main()
