"""A whole mission through ROS 2 between two processes: ``sarbot sim-serve`` serves the simulated Waffle over DDS,
``sarbot run --robot ros2`` explores it, maps it and finds its hazards (loopback only: a Cyclone configuration
bound to 127.0.0.1, multicast off)."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("cyclonedds", reason="ROS 2 over DDS needs the optional 'ros2' extra (cyclonedds)")

from sarbot.io.dds import loopback_config
from tests.cli.test_commands import GOOD


def sarbot_env() -> dict[str, str]:
    return dict(os.environ, CYCLONEDDS_URI=loopback_config(), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))


def tiny_world_served(tmp_path: Path, domain: int) -> tuple[Path, subprocess.Popen[str]]:
    """The tiny world's file and a ``sarbot sim-serve`` of it at real time on ``domain`` (loopback only)."""
    scn = tmp_path / "tiny.yaml"
    scn.write_text(yaml.safe_dump(GOOD))
    cmd = [
        sys.executable,
        "-m",
        "sarbot.cli",
        "sim-serve",
        "--scenario",
        str(scn),
        "--rate",
        "1",
        "--ros-domain",
        str(domain),
    ]
    server = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=sarbot_env())
    return scn, server


def test_no_robot_on_the_domain_is_one_line_and_exit_2(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "sarbot.cli", "run", "--robot", "ros2", "--ros-domain", "91", "--ros-timeout", "1",
           "--out", str(tmp_path / "o")]  # fmt: skip
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=sarbot_env())
    assert res.returncode == 2 and "Traceback" not in res.stdout + res.stderr
    assert "no message on /odom, /scan, /tf_static, /clock" in res.stderr and "ROS domain 91" in res.stderr


@pytest.mark.slow
def test_a_mission_over_dds_maps_the_world_and_finds_its_hazards(tmp_path: Path) -> None:
    scn, server = tiny_world_served(tmp_path, 92)
    env = sarbot_env()
    try:
        time.sleep(2.0)
        out = tmp_path / "run"
        cmd = [sys.executable, "-m", "sarbot.cli", "run", "--robot", "ros2", "--ros-domain", "92", "--scenario",
               str(scn), "--max-time", "120", "--out", str(out), "--ros-timeout", "60"]  # fmt: skip
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=400, env=env)
    finally:
        server.send_signal(2)  # Ctrl-C: it ends cleanly
        s_out, s_err = server.communicate(timeout=60)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in s_err and "commands received" in s_out
    report = json.loads((out / "report.json").read_text())
    assert report["coverage"] > 0.9  # it may end by exhausting the frontiers or at the time limit: DDS timing varies
    assert report["path_length_m"] is None and report["slam"]["ate_mean_m"] is None  # no ground truth over ROS 2
    hs = report["hazard_summary"]
    # both hazards found (matched one to one within DESIGN.md's 1 m); through DDS a hazard is now and then placed
    # far worse than in the simulator's own missions (docs/ros2.md, Limits), so no tighter bound here
    assert hs["fire"]["found"] == 1 and hs["victim"]["found"] == 1, report["hazards"]


@pytest.mark.slow
def test_ctrl_c_over_dds_writes_the_partial_report(tmp_path: Path) -> None:
    scn, server = tiny_world_served(tmp_path, 93)
    env = sarbot_env()
    out = tmp_path / "run"
    try:
        time.sleep(2.0)
        run = subprocess.Popen(
            [sys.executable, "-m", "sarbot.cli", "run", "--robot", "ros2", "--ros-domain", "93", "--scenario", str(scn),
             "--out", str(out), "--ros-timeout", "60"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        )  # fmt: skip
        deadline = time.time() + 90
        while not (out / "camera_start.png").exists() and time.time() < deadline:
            time.sleep(0.2)
        time.sleep(3.0)
        run.send_signal(2)
        _, err = run.communicate(timeout=120)
    finally:
        server.send_signal(2)
        server.communicate(timeout=60)
    assert run.returncode == 130 and "Traceback" not in err
    assert json.loads((out / "report.json").read_text())["termination"] == "interrupted"
