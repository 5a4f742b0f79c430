"""ROS 2 bridge benchmark, on loopback (a Cyclone configuration bound to 127.0.0.1): the /scan -> /cmd_vel
latency (a process publishes scans at the LDS-01's 5 Hz, another answers each with a /cmd_vel, as a stack's
decision would; median and p99 of the round trip), the CPU the answering side spends per second, and the message
rates a served simulator sustains at the TurtleBot3's rates (``sarbot sim-serve``: /scan 5 Hz, /odom 30 Hz,
camera 5 Hz, /clock 100 Hz of sim time).

Run: ``.venv/bin/python benchmarks/ros2.py [--scans 100] [--serve-s 10]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import textwrap
import time

import numpy as np

from sarbot.io import dds

ANSWER = textwrap.dedent(
    """
    import resource, sys, time
    from sarbot.io import dds, rosmsg
    from sarbot.core.messages import Twist
    bus = dds.Bus(int(sys.argv[1]))
    scans = bus.subscription("/scan", "sensor_msgs/msg/LaserScan", dds.SENSOR_DATA)
    cmd = bus.publisher("/cmd_vel", "geometry_msgs/msg/TwistStamped", dds.DEFAULT)
    t0, c0, n = time.monotonic(), resource.getrusage(resource.RUSAGE_SELF), 0
    while time.monotonic() - t0 < float(sys.argv[2]):
        for m in scans.take():
            t = rosmsg.time_s(m.header.stamp)
            cmd.publish(rosmsg.twist_stamped_msg(t, Twist(0.1, 0.0)))
            n += 1
        time.sleep(0.0005)
    c1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime) / (time.monotonic() - t0)
    print(n, cpu, flush=True)
    """
)


def latency(domain: int, scans: int) -> None:
    from sarbot.core.messages import LaserScan
    from sarbot.io import rosmsg

    period = 0.2
    duration = scans * period + 6.0
    child = subprocess.Popen(
        [sys.executable, "-c", ANSWER, str(domain), str(duration)], stdout=subprocess.PIPE, text=True
    )
    bus = dds.Bus(domain)
    pub = bus.publisher("/scan", "sensor_msgs/msg/LaserScan", dds.SENSOR_DATA)
    sub = bus.subscription("/cmd_vel", "geometry_msgs/msg/TwistStamped", dds.DEFAULT)
    deadline = time.monotonic() + 20
    while (pub.matched() == 0 or sub.matched() == 0) and time.monotonic() < deadline:
        time.sleep(0.05)
    ranges = np.full(360, 2.0)
    rtt: list[float] = []
    sent: dict[float, float] = {}
    for k in range(scans):
        t = round(k * period, 3)
        sent[t] = time.monotonic()
        pub.publish(rosmsg.laserscan_msg(LaserScan(t, -np.pi, np.pi / 180, 0.12, 3.5, ranges, "base_scan")))
        end = time.monotonic() + period
        while time.monotonic() < end:
            for m in sub.take():
                ts = round(rosmsg.time_s(m.header.stamp), 3)
                if ts in sent:
                    rtt.append(time.monotonic() - sent.pop(ts))
            time.sleep(0.0002)
    out, _ = child.communicate(timeout=duration + 30)
    _, cpu = out.split()
    ms = np.array(rtt) * 1000
    print(f"/scan -> /cmd_vel round trip over {len(ms)} of {scans} scans: median {np.median(ms):.2f} ms, "
          f"p99 {np.percentile(ms, 99):.2f} ms; the answering side {float(cpu) * 100:.1f} % of a core")  # fmt: skip


def serve(domain: int, seconds: float) -> None:
    from sarbot.runners.sim_serve import ServeOptions, SimServer
    from sarbot.world.scenario import load_scenario

    server = SimServer(load_scenario("warehouse"), ServeOptions(rate=1.0, domain=domain))
    c0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    server.serve(until_s=seconds)
    wall = time.monotonic() - t0
    c1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime) / wall
    print(
        f"sim-serve, warehouse, {seconds:g} s at 1x: {wall:.1f} s of wall time ({seconds / wall:.2f}x real time), "
        f"{cpu * 100:.0f} % of a core; /scan 5 Hz, /odom 30 Hz, camera 5 Hz (rgb8 + 32FC1), /clock 100 Hz"
    )
    server.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scans", type=int, default=100)
    ap.add_argument("--serve-s", type=float, default=10.0)
    args = ap.parse_args()
    os.environ["CYCLONEDDS_URI"] = dds.loopback_config()  # loopback only, whatever the environment says
    latency(88, args.scans)
    serve(89, args.serve_s)


if __name__ == "__main__":
    main()
