"""The sarbot command as a user meets it: real subprocesses, exit codes, one-line errors, no tracebacks."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.contract import REPORT_KEYS

GOOD = {
    "name": "tiny",
    "size": [4, 4],
    "victims": [{"center": [1.2, 1.2]}],
    "fires": [{"center": [-1.2, 1.2], "size": [0.4, 0.4]}],
}


def sarbot(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sarbot.cli", *args], capture_output=True, text=True, timeout=300, cwd=cwd
    )


@pytest.mark.parametrize(
    ("patch", "needle"),
    [
        ({"lights": 3}, "lights: unknown key"),
        ({"size": ["a", 4]}, "size.0"),
        ({"victims": [{"center": [5, 0]}]}, "victims.0: lies outside the walls"),
        ({"robot": {"start": [1.2, 1.2, 0]}}, "robot.start: (1.2, 1.2) collides with victims.0"),
    ],
)
def test_bad_scenario_one_line_error(tmp_path: Path, patch: dict[str, object], needle: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(GOOD | patch))
    out = tmp_path / "out"
    res = sarbot("run", "--scenario", str(path), "--out", str(out), "--max-time", "1")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr + res.stdout
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "bad.yaml" in lines[0] and needle in lines[0]
    assert not out.exists()


def test_unknown_builtin_and_bad_option(tmp_path: Path) -> None:
    res = sarbot("run", "--scenario", "moon", "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "unknown scenario 'moon'" in res.stderr and "Traceback" not in res.stderr
    res = sarbot("run", "--max-time", "-3", "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "--max-time" in res.stderr


def test_run_writes_outputs(tmp_path: Path) -> None:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    out = tmp_path / "run"
    res = sarbot("run", "--scenario", str(path), "--out", str(out), "--max-time", "200", "--seed", "4")
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "report.json").read_text())
    for key in REPORT_KEYS:
        assert key in report
    assert report["scenario"] == "tiny" and report["seed"] == 4
    assert report["termination"] in ("no_frontiers", "all_blacklisted") and report["navigation"]["collisions"] == 0
    assert report["strategy"] == "gain" and report["path_length_m"] > 1.0
    assert report["hazard_summary"]["victim"]["truth"] == 1
    assert 0.5 < report["coverage"] <= 1.0
    assert report["slam"]["ate_mean_m"] < 0.05
    for name in (
        "trajectory.tum",
        "groundtruth.tum",
        "map.pgm",
        "map.yaml",
        "map.png",
        "coverage.csv",
        "camera_start.png",
        "topdown.png",
        "config.yaml",
        "scenario.yaml",
    ):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob(".*.tmp"))
    # the console: a line per new hazard, no DETECTION SUMMARY blocks, the final table
    assert "new victim at" in res.stdout and "DETECTION SUMMARY" not in res.stdout
    assert "victims found / truth" in res.stdout and len(res.stdout.splitlines()) <= 80


def test_paper_detections_print_the_reference_blocks(tmp_path: Path) -> None:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    args = ("run", "--scenario", str(path), "--max-time", "200", "--seed", "4", "--out")
    res = sarbot(*args, str(tmp_path / "r"), "--detections", "loud")
    assert res.returncode == 2 and "--detections 'loud'" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "r").exists()
    res = sarbot(*args, str(tmp_path / "p"), "--detections", "paper")
    assert res.returncode == 0, res.stderr
    assert "===== DETECTION SUMMARY =====" in res.stdout and "*** VICTIM DETECTED! ***" in res.stdout


def test_render_and_scenarios(tmp_path: Path) -> None:
    res = sarbot("render", "--scenario", "office", "--out", str(tmp_path), "--yaw-deg", "90")
    assert res.returncode == 0, res.stderr
    assert all((tmp_path / n).stat().st_size > 1000 for n in ("topdown.png", "camera.png", "depth.png"))
    res = sarbot("scenarios")
    assert res.returncode == 0 and "warehouse" in res.stdout and "hall" in res.stdout


def test_config_defaults_and_bad_config(tmp_path: Path) -> None:
    res = sarbot("config")
    assert res.returncode == 0
    cfg = yaml.safe_load(res.stdout)
    assert cfg["slam"]["resolution_m"] == 0.05 and cfg["sim"]["lidar"]["beams"] == 360
    bad = tmp_path / "c.yaml"
    bad.write_text("nav:\n  planner_speed: 3\n")
    res = sarbot("run", "--config", str(bad), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "c.yaml: nav.planner_speed: unknown key" in res.stderr
    assert "Traceback" not in res.stderr
    bad.write_text("nav:\n  planner: teleport\n")
    res = sarbot("run", "--config", str(bad), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "nav.planner" in res.stderr and "unknown planner" in res.stderr


def test_slam_log_cli(tmp_path: Path) -> None:
    log = tmp_path / "x.log"
    log.write_text("not a log\n")
    res = sarbot("slam-log", str(log), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "not a Carmen log" in res.stderr and "Traceback" not in res.stderr


def test_detector_commands_bad_input(tmp_path: Path) -> None:
    r = sarbot("eval-detector", str(tmp_path / "nowhere"))
    assert r.returncode == 2
    assert "nowhere: no such image folder" in r.stderr
    assert "Traceback" not in r.stderr
    r = sarbot("eval-detector", str(tmp_path), "--model", str(tmp_path / "m.onnx"))
    assert r.returncode == 2
    assert "m.onnx: detector model not found" in r.stderr
    r = sarbot("train-detector", "--data", str(tmp_path / "data.yaml"))
    assert r.returncode == 2
    assert "data.yaml not found" in r.stderr
    (tmp_path / "data.yaml").write_text("names: {0: fire}\n")
    r = sarbot("make-dataset", "--out", str(tmp_path))
    assert r.returncode == 2
    assert "already holds a dataset" in r.stderr


def test_make_dataset_then_eval_detector(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    out = tmp_path / "ds"
    r = sarbot("make-dataset", "--out", str(out), "--images", "6", "--per-scene", "3", "--val-fraction", "0.5")
    assert r.returncode == 0, r.stderr
    assert (out / "data.yaml").is_file()
    r = sarbot("eval-detector", str(out / "images" / "val"), "--json", str(tmp_path / "eval.json"))
    assert r.returncode == 0, r.stderr
    figures = json.loads((tmp_path / "eval.json").read_text())
    assert figures["images"] == 3
    assert 0.0 <= figures["map50"] <= 1.0
    assert set(figures["classes"]) == {"fire", "smoke"}


def test_run_with_a_missing_detector_model(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text("perception:\n  fire_detector: yolo\n  yolo:\n    model: /nowhere/m.onnx\n")
    r = sarbot("run", "--config", str(cfg), "--max-time", "5", "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert "m.onnx: detector model not found" in r.stderr
    assert "Traceback" not in r.stderr


def test_make_scenario_writes_a_building_that_loads(tmp_path: Path) -> None:
    path = tmp_path / "b.yaml"
    res = sarbot("make-scenario", "--seed", "4", "--layout", "hall", "--out", str(path))
    assert res.returncode == 0, res.stderr
    assert path.read_text().startswith("# sarbot make-scenario --seed 4 --layout hall\n")
    again = tmp_path / "again.yaml"
    sarbot("make-scenario", "--seed", "4", "--layout", "hall", "--out", str(again))
    assert again.read_text().replace("again", "b") == path.read_text()  # the seed decides the building
    res = sarbot("render", "--scenario", str(path), "--out", str(tmp_path / "look"))
    assert res.returncode == 0, res.stderr
    res = sarbot("make-scenario", "--layout", "castle", "--out", str(path))
    assert res.returncode == 2 and "--layout: 'castle'" in res.stderr and "Traceback" not in res.stderr


EXAMPLE_PLUGIN = Path(__file__).resolve().parents[2] / "examples" / "plugins" / "closest_frontier.py"


def test_run_with_the_example_plugin_strategy(tmp_path: Path) -> None:
    path = tmp_path / "corridor.yaml"  # longer than the LiDAR's range: the strategy has to send the robot
    path.write_text(yaml.safe_dump({"name": "corridor", "size": [10, 3], "robot": {"start": [-4.0, 0.0, 0.0]}}))
    out = tmp_path / "run"
    args = ("run", "--scenario", str(path), "--no-camera", "--quiet", "--max-time", "200", "--out", str(out))
    res = sarbot(*args, "--plugin", str(EXAMPLE_PLUGIN), "--strategy", "closest")
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["strategy"] == "closest" and report["termination"] == "no_frontiers"
    assert report["coverage"] > 0.98 and report["navigation"]["goals_sent"] >= 1
    # the saved config names the plugin, so the run folder's config.yaml reruns it as it was
    saved = yaml.safe_load((out / "config.yaml").read_text())["mission"]
    assert saved["plugins"] == [str(EXAMPLE_PLUGIN)]
    again = sarbot(*args[:-1], str(tmp_path / "again"), "--config", str(out / "config.yaml"), "--strategy", "closest")
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "again" / "report.json").read_text())["path_length_m"] == report["path_length_m"]


def test_bad_plugin_and_plugin_listing(tmp_path: Path) -> None:
    broken = tmp_path / "broken.py"
    broken.write_text("import no_such_dependency_of_a_plugin\n")
    res = sarbot("run", "--plugin", str(broken), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "Traceback" not in res.stderr + res.stdout
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "broken.py" in lines[0] and "no_such_dependency_of_a_plugin" in lines[0]
    res = sarbot("run", "--strategy", "closest", "--out", str(tmp_path / "o"))  # without its plugin
    assert res.returncode == 2 and "--strategy 'closest': choose one of" in res.stderr
    assert not (tmp_path / "o").exists()
    res = sarbot("plugins")
    assert res.returncode == 0 and "gain, largest, nearest, random, tour" in res.stdout and "dijkstra" in res.stdout
    res = sarbot("plugins", "--plugin", str(EXAMPLE_PLUGIN))
    assert res.returncode == 0 and "closest, gain, largest" in res.stdout and "closest_frontier.py" in res.stdout
    res = sarbot("plugins", "--plugin", str(broken))
    assert res.returncode == 2 and "broken.py" in res.stderr and "Traceback" not in res.stderr


def test_a_config_names_what_a_command_line_plugin_registers(tmp_path: Path) -> None:
    detector = tmp_path / "no_fire_detector.py"
    detector.write_text(
        "from sarbot.perception.fire import register_fire_detector\n\n"
        "class Never:\n"
        "    def detect(self, rgb, stamp_s=0.0):\n"
        "        return []\n\n"
        "@register_fire_detector('never-test')\n"
        "def make(params):\n"
        "    return Never()\n"
    )
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("perception: {fire_detector: never-test}\n")
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    args = ("run", "--scenario", str(path), "--config", str(cfg), "--max-time", "30", "--quiet")
    res = sarbot(*args, "--out", str(tmp_path / "a"))
    assert res.returncode == 2 and "unknown fire detector 'never-test'" in res.stderr
    res = sarbot(*args, "--out", str(tmp_path / "b"), "--plugin", str(detector))
    assert res.returncode == 0, res.stderr
    report = json.loads((tmp_path / "b" / "report.json").read_text())
    # the plugin detector ran the mission: a detector that never fires finds no fire
    assert report["perception"]["fire_detector"] == "never-test"
    assert report["hazard_summary"]["fire"]["found"] == 0


def test_navigate_with_a_plugin_planner(tmp_path: Path) -> None:
    planner = tmp_path / "straight_planner.py"
    planner.write_text(
        "from sarbot.nav.planner import register_planner\n\n"
        "@register_planner('straight-test')\n"
        "def straight(cost, start, goal):\n"
        "    # a straight run of cells (the open warehouse middle has nothing in the way)\n"
        "    n = max(abs(goal[0] - start[0]), abs(goal[1] - start[1]), 1)\n"
        "    return [(start[0] + (goal[0] - start[0]) * k // n, start[1] + (goal[1] - start[1]) * k // n)\n"
        "            for k in range(n + 1)]\n"
    )
    args = ("navigate", "--goal", "2", "0", "--planner", "straight-test", "--out", str(tmp_path / "nav"))
    res = sarbot(*args)
    assert res.returncode == 2 and "--planner 'straight-test': choose one of" in res.stderr
    res = sarbot(*args, "--plugin", str(planner))
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "nav" / "navigate.json").read_text())["goals"][0]["status"] == "succeeded"


def test_detect_on_photos_and_its_bad_input(tmp_path: Path) -> None:
    import cv2
    import numpy as np

    img = np.full((120, 160, 3), 100, np.uint8)
    img[30:90, 50:110] = (20, 120, 250)
    cv2.imwrite(str(tmp_path / "p.jpg"), img)
    (tmp_path / "cut.jpg").write_bytes((tmp_path / "p.jpg").read_bytes()[:400])
    out = tmp_path / "det"
    res = sarbot("detect", str(tmp_path / "p.jpg"), str(tmp_path / "cut.jpg"), "--out", str(out), "--conf", "0.01")
    assert res.returncode == 0, res.stderr
    assert "unreadable" in res.stdout and "cut.jpg" in res.stdout and (out / "p.jpg").is_file()
    assert all(json.loads(ln)["file"].endswith("p.jpg") for ln in (out / "detections.jsonl").read_text().splitlines())
    # the shipped model's terms, from its metadata: its licence and the photos' credit
    assert "model licence: AGPL-3.0" in res.stdout and "aj-garcia-736tc" in res.stdout
    for args, needle in (
        ((str(tmp_path / "none.jpg"),), "none.jpg: no such file or folder"),
        ((str(tmp_path / "p.jpg"), "--model", str(tmp_path / "p.jpg")), "not a readable ONNX model"),
        ((str(tmp_path / "cut.jpg"), "--out", str(tmp_path / "d2")), "unreadable"),
    ):
        res = sarbot("detect", *args)
        assert res.returncode == 2, (args, res.stdout, res.stderr)
        assert needle in res.stdout + res.stderr and "Traceback" not in res.stdout + res.stderr


def test_run_a_team_from_the_scenarios_robots_list(tmp_path: Path) -> None:
    team = {k: v for k, v in GOOD.items() if k != "victims"} | {
        "robots": [{"start": [-1.0, -1.2, 0.0]}, {"start": [1.0, -1.2, 3.14159]}]
    }
    path = tmp_path / "team.yaml"
    path.write_text(yaml.safe_dump(team))
    out = tmp_path / "run"
    res = sarbot("run", "--scenario", str(path), "--out", str(out), "--max-time", "150", "--no-camera")
    assert res.returncode == 0, res.stderr
    assert "robots=2" in res.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["team"]["robots"] == 2 and [r["start"][0] for r in report["robots"]] == [-1.0, 1.0]
    assert report["navigation"]["collisions"] == 0 and report["coverage"] > 0.9


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--robots", "5"], "--robots 5: tiny: room for"),
        (["--robots", "2", "--robot", "ros2"], "a team runs in the simulator"),
        (["--robots", "0"], "--robots"),
    ],
)
def test_bad_team_requests_one_line_error(tmp_path: Path, args: list[str], needle: str) -> None:
    small = GOOD | {"size": [1.6, 1.6], "victims": [], "fires": []}
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(small))
    out = tmp_path / "out"
    res = sarbot("run", "--scenario", str(path), "--out", str(out), "--max-time", "1", *args)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr + res.stdout and needle in res.stderr
    assert not out.exists()
