"""Hostile and careless input at every surface of the command line, in subprocesses: each bad input gives exit 2
and one line naming the file or option and the reason, never a traceback, and nothing is written; interrupted and
failing missions leave a valid partial report."""

import gzip
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tests.cli.test_commands import GOOD, sarbot
from tests.contract import strategy_plugin


def one_clean_line(res: subprocess.CompletedProcess[str], *needles: str) -> None:
    out = res.stdout + res.stderr
    assert res.returncode == 2, out
    assert "Traceback" not in out
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    for n in needles:
        assert n in lines[0], (n, lines[0])


def write(path: Path, text: str | bytes) -> Path:
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


@pytest.mark.parametrize(
    ("patch", "needle"),
    [
        ({"size": [float("nan"), 4]}, "size.0: Input should be a finite number"),
        ({"size": ["16", 4]}, "size.0: Input should be a valid number"),
        ({"size": [400, 4]}, "size.0: Input should be less than or equal to 150"),
        ({"wall_thickness": 3}, "leaves no room"),
        ({"walls": [{"start": [0, 0], "end": [0, 0]}]}, "walls.0: Value error, start and end are the same point"),
        ({"walls": [{"start": [0, -1.5], "end": [20, -1.5]}]}, "walls.0: runs outside the building"),
        ({"victims": [{"center": [0.5, float("inf")]}]}, "victims.0.center.1: Input should be a finite number"),
        ({"robot": {"start": [0, 0, float("nan")]}}, "robot.start.2: Input should be a finite number"),
        ({"obstacles": [{"shape": "box", "center": [0, 1], "size": [0.2, 0.2]}] * 2001}, "2003 objects: at most 2000"),
    ],
)
def test_bad_scenarios(tmp_path: Path, patch: dict[str, object], needle: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(GOOD | patch))
    res = sarbot("run", "--scenario", str(f), "--out", str(tmp_path / "o"), "--no-camera")
    one_clean_line(res, "bad.yaml", needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("run", "--seed", "-3"), "Invalid value for '--seed'"),
        (("run", "--max-time", "nan"), "--max-time"),
        (("run", "--out", ""), "--out '.': give a folder of its own"),
        (("run", "--detections", "all"), "--detections 'all'"),
        (("reproduce", "--max-time", "-1"), "--max-time"),
        (("reproduce", "--seeds", "0"), "--seeds"),
        (("navigate", "--goal", "1", "nan"), "--goal"),
    ],
)
def test_bad_arguments(tmp_path: Path, args: tuple[str, ...], needle: str) -> None:
    res = sarbot(*args, cwd=tmp_path)
    assert res.returncode == 2 and needle in res.stdout + res.stderr and "Traceback" not in res.stdout + res.stderr


def test_output_paths_that_cannot_be_used(tmp_path: Path) -> None:
    a_file = write(tmp_path / "taken.txt", "x")
    long = tmp_path / ("a" * 300)
    for cmd in (("render",), ("navigate", "--goal", "1", "1"), ("slam-log", str(a_file)), ("make-dataset",)):
        for out, needle in ((a_file, "is not a folder"), (a_file / "sub", "cannot create"), (long, "cannot create")):
            res = sarbot(*cmd, "--out", str(out))
            assert res.returncode == 2, (cmd, out, res.stderr)
            assert needle in res.stderr or "not a Carmen log" in res.stderr, (cmd, res.stderr)
            assert "Traceback" not in res.stderr
    res = sarbot("make-scenario", "--out", str(a_file / "b.yaml"))
    one_clean_line(res, "is not a folder")


@pytest.mark.parametrize(
    ("lines", "needle"),
    [
        ("FLASER 1 1.0 0 0 0 0 0 0 1.0 host 1.0\n", "no FLASER lines"),  # one beam: malformed, nothing left
        ("FLASER 2 1 1 0 0 0 0 0 0 5.0 h 5.0\nFLASER 2 1 1 0 0 0 0 0 0 5.0 h 5.0\n", "same timestamp"),
        ("FLASER 2 1 1 0 0 0 0 0 0 1.0 h 1.0\nFLASER 2 1 1 1e6 0 0 0 0 0 2.0 h 2.0\n", ":2: the pose jumps"),
        ("FLASER 2 1 1 0 0 0 0 0 0 1.0 h 1.0\nFLASER 2 1 1 0 0 0 0 0 0 1e12 h 1e12\n", "leap by more than a day"),
        ("FLASER 2 1 1 0 0 0 0 0 0 1.0 h 1.0\n", "a single scan"),
        ("FLASER 2 nan 1 0 0 0 0 0 0 1.0 h 1.0\nFLASER 2 1 1 0 0 0 0 0 0 2.0 h 2.0\n", "a single scan"),
    ],
)
def test_bad_carmen_logs(tmp_path: Path, lines: str, needle: str) -> None:
    f = write(tmp_path / "x.log", lines)
    one_clean_line(sarbot("slam-log", str(f), "--out", str(tmp_path / "o")), "x.log", needle)
    g = write(tmp_path / "x.log.gz", gzip.compress(lines.encode())[:-9])
    one_clean_line(sarbot("slam-log", str(g), "--out", str(tmp_path / "o")), "x.log.gz")


def test_make_scenario_size_limits(tmp_path: Path) -> None:
    res = sarbot("make-scenario", "--out", str(tmp_path / "b.yaml"), "--size", "200", "20")
    one_clean_line(res, "--size 200 20", "8-120 m")
    assert not (tmp_path / "b.yaml").exists()


def test_slam_log_option_errors(tmp_path: Path) -> None:
    log = write(tmp_path / "x.log", "FLASER 2 1 1 0 0 0 0 0 0 1.0 h 1.0\nFLASER 2 1 1 0.1 0 0 0 0 0 2.0 h 2.0\n")
    o = str(tmp_path / "o")
    one_clean_line(sarbot("slam-log", str(log), "--out", o, "--odometry", "gps"), "--odometry 'gps'")
    one_clean_line(sarbot("slam-log", str(log), "--out", o, "--reference", str(tmp_path / "r.log")), "r.log: file not")
    rel = write(tmp_path / "r.relations", "1 2 0 0 0 0 0 0\n1 2 inf 0 0 0 0 0\n")
    one_clean_line(sarbot("slam-log", str(log), "--out", o, "--relations", str(rel)), "r.relations:2:", "finite")
    ref = write(tmp_path / "other.log", "FLASER 2 7 7 0 0 0 0 0 0 1.0 h 1.0\n")
    one_clean_line(sarbot("slam-log", str(log), "--out", o, "--reference", str(ref)), "other.log: none of its scans")
    odo = write(tmp_path / "odo.json", "[1, 2]")
    one_clean_line(sarbot("slam-log", str(log), "--out", o, "--odometry-file", str(odo)), "odo.json: not an odometry")
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    write(tmp_path / "bag" / "metadata.yaml", "rosbag2_bagfile_information: {version: 99}")
    res = sarbot("replay", str(tmp_path / "bag"), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "bag" in res.stderr and "Traceback" not in res.stderr
    res = sarbot("replay", str(tmp_path / "nope"), "--out", str(tmp_path / "o"))
    one_clean_line(res, "nope: no such bag")


def test_plugins_that_exit_or_fail(tmp_path: Path) -> None:
    quits = write(tmp_path / "quits.py", "import sys\nsys.exit(0)\n")
    one_clean_line(sarbot("run", "--plugin", str(quits), "--out", str(tmp_path / "o")), "quits.py", "sys.exit(0)")
    boom = strategy_plugin(tmp_path / "boom.py", "boom", "raise RuntimeError('bad plugin')")
    scn = tmp_path / "tiny.yaml"
    scn.write_text(yaml.safe_dump(GOOD))
    out = tmp_path / "run"
    res = sarbot("run", "--scenario", str(scn), "--plugin", str(boom), "--strategy", "boom", "--no-camera",
                 "--record", "--out", str(out))  # fmt: skip
    assert res.returncode == 1 and "Traceback" not in res.stdout + res.stderr
    assert "boom.py" in res.stderr and "RuntimeError: bad plugin" in res.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["termination"] == "error" and report["error"]["plugin"] == str(boom)
    assert report["recording"] == {"bag": "bag.partial", "complete": False} and (out / "bag.partial").is_dir()
    assert not (out / "bag").exists() and "RuntimeError" in (out / "error.txt").read_text()


def test_sigterm_leaves_a_partial_report_and_exit_130(tmp_path: Path) -> None:
    scn = tmp_path / "tiny.yaml"
    scn.write_text(yaml.safe_dump(GOOD))
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "sarbot.cli", "run", "--scenario", str(scn), "--out", str(out), "--record"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while not (out / "camera_start.png").exists() and time.time() < deadline:  # the mission's loop is running
        time.sleep(0.2)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)  # a second signal waits for the report
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stdout + stderr and "the report is partial" in stderr
    report = json.loads((out / "report.json").read_text())
    assert report["termination"] == "interrupted" and report["sim_time_s"] > 0
    assert (out / "bag" / "metadata.yaml").is_file() and (out / "report.json").stat().st_mode & 0o044 == 0o044


def test_training_data_with_a_bad_label_stops_before_training(tmp_path: Path) -> None:
    import cv2
    import numpy as np

    for split in ("train", "val"):
        (tmp_path / "images" / split).mkdir(parents=True)
        (tmp_path / "labels" / split).mkdir(parents=True)
        cv2.imwrite(str(tmp_path / "images" / split / "a.png"), np.zeros((8, 8, 3), np.uint8))
        (tmp_path / "labels" / split / "a.txt").write_text("0 0.5 0.5 0.2 0.2\n")
    (tmp_path / "labels" / "train" / "a.txt").write_text("0 0.5 0.5 0.2 0.2\n7 0.5 0.5 nan 0.2\n")
    write(tmp_path / "data.yaml", "path: .\ntrain: images/train\nval: images/val\nnames: {0: fire, 1: smoke}\n")
    res = sarbot("train-detector", "--data", str(tmp_path / "data.yaml"), "--out", str(tmp_path / "runs"))
    one_clean_line(res, "labels/train/a.txt:2")


def test_a_plugin_that_exits_mid_mission_ends_it_with_a_report(tmp_path: Path) -> None:
    quitter = strategy_plugin(tmp_path / "quitter.py", "quitter", "sys.exit(3)", imports="import sys\n")
    scn = tmp_path / "tiny.yaml"
    scn.write_text(yaml.safe_dump(GOOD))
    out = tmp_path / "run"
    res = sarbot("run", "--scenario", str(scn), "--plugin", str(quitter), "--strategy", "quitter", "--no-camera",
                 "--out", str(out))  # fmt: skip
    assert res.returncode == 1 and "quitter.py: SystemExit" in res.stderr
    assert json.loads((out / "report.json").read_text())["termination"] == "error"
