"""ROS 2 over DDS: every message type sarbot uses has the same CDR bytes in Cyclone DDS as in rosbags' ROS 2
serialisation, both ways; two processes exchange messages on loopback (a Cyclone configuration bound to
127.0.0.1, multicast off)."""

import os
import subprocess
import sys
import textwrap
import time
from typing import Any

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="ROS 2 over DDS needs the optional 'ros2' extra (cyclonedds)")

from sarbot.io import dds
from sarbot.io.rosmsg import TYPESTORE

USED = [
    "sensor_msgs/msg/LaserScan", "nav_msgs/msg/Odometry", "sensor_msgs/msg/Imu", "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/CameraInfo", "tf2_msgs/msg/TFMessage",
    "geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped", "nav_msgs/msg/OccupancyGrid", "nav_msgs/msg/Path",
    "visualization_msgs/msg/MarkerArray", "rosgraph_msgs/msg/Clock",
]  # fmt: skip
NUMPY = {
    "int8": np.int8, "uint8": np.uint8, "byte": np.uint8, "char": np.uint8, "int16": np.int16, "uint16": np.uint16,
    "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64, "float32": np.float32,
    "float64": np.float64, "bool": np.bool_,
}  # fmt: skip


def sample(msgtype: str, rng: np.random.Generator, depth: int = 0) -> Any:
    """A message of ``msgtype`` with every field set to something other than its default."""
    _, fields = TYPESTORE.fielddefs[msgtype]
    kwargs = {name: value(node, rng, depth) for name, node in fields}
    return TYPESTORE.types[msgtype](**kwargs)


def scalar(name: str, rng: np.random.Generator) -> Any:
    if name == "string":
        return "frame_" + str(int(rng.integers(0, 100)))
    if name == "bool":
        return bool(rng.integers(0, 2))
    if name.startswith("float"):
        return float(rng.normal())
    info = np.iinfo(NUMPY[name])
    return int(rng.integers(max(info.min, -1000), min(info.max, 1000)))


def value(node: tuple[Any, Any], rng: np.random.Generator, depth: int) -> Any:
    kind, details = int(node[0]), node[1]
    if kind == 1:
        return scalar(details[0], rng)
    if kind == 2:
        return sample(details, rng, depth + 1)
    elem, n = details
    n = n if kind == 3 else (2 if depth < 2 else 1)
    if int(elem[0]) == 1 and elem[1][0] in NUMPY:
        return np.array([scalar(elem[1][0], rng) for _ in range(n)], dtype=NUMPY[elem[1][0]])
    return [value(elem, rng, depth + 1) for _ in range(n)]


@pytest.mark.parametrize("msgtype", USED)
def test_cdr_bytes_are_the_same_both_ways(msgtype: str) -> None:
    rng = np.random.default_rng(7)
    for _ in range(3):
        msg = sample(msgtype, rng)
        ros = bytes(TYPESTORE.serialize_cdr(msg, msgtype))
        obj = dds.to_dds(msg, msgtype)
        assert type(obj).__name__ == msgtype.split("/")[-1] + "_"
        assert obj.serialize() == ros  # rosbags -> Cyclone -> bytes
        back = dds.from_dds(obj, msgtype)
        assert bytes(TYPESTORE.serialize_cdr(back, msgtype)) == ros  # and back again


def test_names_follow_ros2() -> None:
    assert dds.dds_type_name("sensor_msgs/msg/LaserScan") == "sensor_msgs::msg::dds_::LaserScan_"
    assert dds.topic_name("/scan") == "rt/scan" and dds.topic_name("camera/image_raw") == "rt/camera/image_raw"
    assert dds.dds_type("sensor_msgs/msg/LaserScan").__idl_typename__ == "sensor_msgs::msg::dds_::LaserScan_"


LISTENER = textwrap.dedent(
    """
    import sys, time
    from sarbot.io import dds
    bus = dds.Bus(int(sys.argv[1]))
    sub = bus.subscription("/scan", "sensor_msgs/msg/LaserScan", dds.SENSOR_DATA)
    deadline = time.time() + 30
    got = []
    while time.time() < deadline and len(got) < 3:
        got += sub.take()
        time.sleep(0.02)
    print(len(got), got[-1].header.frame_id if got else "", float(got[-1].ranges[5]) if got else -1, flush=True)
    """
)


def test_two_processes_exchange_a_scan_on_loopback() -> None:
    from sarbot.core.messages import LaserScan
    from sarbot.io import rosmsg

    env = dict(os.environ, CYCLONEDDS_URI=dds.loopback_config())
    os.environ["CYCLONEDDS_URI"] = env["CYCLONEDDS_URI"]
    domain = 77
    listener = subprocess.Popen(
        [sys.executable, "-c", LISTENER, str(domain)], stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        bus = dds.Bus(domain)
        pub = bus.publisher("/scan", "sensor_msgs/msg/LaserScan", dds.SENSOR_DATA)
        scan = rosmsg.laserscan_msg(LaserScan(1.0, -np.pi, np.pi / 180, 0.12, 3.5, np.full(360, 2.5), "base_scan"))
        for _ in range(300):
            pub.publish(scan)
            if listener.poll() is not None:
                break
            time.sleep(0.05)
        out, _ = listener.communicate(timeout=40)
    finally:
        listener.kill()
    n, frame, r5 = out.split()
    assert int(n) >= 3 and frame == "base_scan" and float(r5) == pytest.approx(2.5)
