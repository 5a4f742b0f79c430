"""``sarbot sweep``: specs checked before anything runs, missions resumed, the same report on every backend."""

import json
from pathlib import Path

import pytest
import yaml

from sarbot.runners.sweep import SweepError, load_spec, parse_ints, plan, run_job, run_sweep
from tests.cli.test_commands import GOOD, sarbot
from tests.contract import strategy_plugin

VOLATILE = {"wall_time_s", "resources", "startup"}  # wall-clock figures: the rest of a report is the seed's


def spec_file(tmp_path: Path, **over: object) -> Path:
    scn = tmp_path / "tiny.yaml"
    scn.write_text(yaml.safe_dump(GOOD))
    doc = {"scenarios": ["tiny.yaml"], "strategies": ["gain"], "seeds": "1-2", "max_time_s": 15.0} | over
    f = tmp_path / "spec.yaml"
    f.write_text(yaml.safe_dump(doc))
    return f


def stable(report: dict[str, object]) -> dict[str, object]:
    return {k: v for k, v in report.items() if k not in VOLATILE}


def test_seed_ranges() -> None:
    assert parse_ints("1-3,7,10-11") == [1, 2, 3, 7, 10, 11] and parse_ints(5) == [5] and parse_ints([2, 1]) == [2, 1]
    for bad in ("3-1", "a", "1-"):
        with pytest.raises(ValueError, match=r"is not N or A-B|low to high"):
            parse_ints(bad)


def test_the_plan_crosses_everything_and_lays_out_folders(tmp_path: Path) -> None:
    f = spec_file(tmp_path, strategies=["gain", "nearest"], configs={"a": {}, "b": {"explore": {"period_s": 2.0}}})
    jobs = plan(load_spec(f), f, tmp_path / "out")
    assert len(jobs) == 2 * 2 * 2
    assert jobs[0].out_dir == tmp_path / "out" / "tiny" / "gain" / "a" / "1"
    assert {j.key for j in jobs} == {("tiny", s, c, n) for s in ("gain", "nearest") for c in "ab" for n in (1, 2)}


def test_random_buildings_are_written_once(tmp_path: Path) -> None:
    f = spec_file(tmp_path, scenarios=["random:3-4", "warehouse"])
    jobs = plan(load_spec(f), f, tmp_path / "out")
    assert sorted({j.scenario for j in jobs}) == ["building3", "building4", "warehouse"]
    assert (tmp_path / "out" / "_scenarios" / "building3.yaml").is_file()


@pytest.mark.parametrize(
    ("over", "needle"),
    [
        ({"robots": 3}, "robots: unknown key"),
        ({"scenarios": ["moon"]}, "scenarios: moon"),
        ({"strategies": ["magic"]}, "strategies.0: 'magic' is not one of"),
        ({"seeds": []}, "seeds: List should have at least 1 item"),
        ({"scenarios": []}, "scenarios: List should have at least 1 item"),
        ({"configs": {"x": {"slam": {"resolution_m": "fine"}}}}, "configs.x: slam.resolution_m"),
        ({"max_time_s": float("inf")}, "max_time_s: Input should be a finite number"),
    ],
)
def test_a_bad_spec_stops_before_any_mission(tmp_path: Path, over: dict[str, object], needle: str) -> None:
    f = spec_file(tmp_path, **over)
    res = sarbot("sweep", str(f), "--out", str(tmp_path / "out"))
    assert res.returncode == 2 and "Traceback" not in res.stdout + res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], lines
    assert not (tmp_path / "out" / "tiny").exists()


def test_an_unreachable_ray_head_is_named_before_anything_runs(tmp_path: Path) -> None:
    res = sarbot("sweep", str(spec_file(tmp_path)), "--out", str(tmp_path / "out"), "--ray", "127.0.0.1:9")
    assert res.returncode == 2 and "--ray 127.0.0.1:9: cannot reach a Ray head" in res.stderr
    assert not (tmp_path / "out" / "tiny").exists()


def test_a_sweep_resumes_and_summarises(tmp_path: Path) -> None:
    f = spec_file(tmp_path)
    out = tmp_path / "out"
    first = run_sweep(load_spec(f), f, out, workers=2)
    assert [o.status for o in first] == ["done", "done"]
    (out / "tiny" / "gain" / "default" / "2" / "report.json").unlink()  # as if killed during that mission
    seen = []
    again = run_sweep(load_spec(f), f, out, workers=1, progress=lambda k, n, o: seen.append(o.status))
    assert sorted(seen) == ["done", "skipped"] and [o.status for o in again] == ["skipped", "done"]
    assert stable(again[1].report or {}) == stable(first[1].report or {})  # the rerun gives the same mission
    rows = (out / "summary.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("scenario,strategy,config,seed,status")
    md = (out / "summary.md").read_text()
    assert "| tiny | gain | default | 2 | 0 |" in md and "Missions meeting each criterion" in md
    assert (out / "coverage_tiny.png").stat().st_size > 5000


def test_a_failed_mission_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    boom = strategy_plugin(tmp_path / "boom.py", "boom-sweep", "raise RuntimeError('bad plugin')")
    f = spec_file(tmp_path, strategies=["boom-sweep", "gain"], seeds=[1], configs={"p": {"plugins": [str(boom)]}})
    from sarbot.core.plugins import load_plugins

    load_plugins([str(boom)])
    outcomes = run_sweep(load_spec(f), f, tmp_path / "out", workers=1)
    assert [o.status for o in outcomes] == ["failed", "done"]
    assert "bad plugin" in (outcomes[0].error or "")
    assert json.loads((tmp_path / "out" / "tiny" / "boom-sweep" / "p" / "1" / "error.json").read_text())


def test_the_report_is_the_same_on_every_backend(tmp_path: Path) -> None:
    f = spec_file(tmp_path, seeds=[3])
    (job,) = plan(load_spec(f), f, tmp_path / "a")
    direct = run_job(job)
    pooled = run_sweep(load_spec(f), f, tmp_path / "b", workers=2)[0]
    assert direct.report is not None and pooled.report is not None
    assert stable(direct.report) == stable(pooled.report)


@pytest.mark.slow
def test_ray_runs_a_sweep_with_four_workers_and_the_same_reports(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    f = spec_file(tmp_path, seeds="1-4", strategies=["gain", "nearest"], max_time_s=10.0)
    with_ray = run_sweep(load_spec(f), f, tmp_path / "ray", workers=4, ray_address="auto")
    assert len(with_ray) == 8 and all(o.status == "done" for o in with_ray)
    local = run_sweep(load_spec(f), f, tmp_path / "local", workers=2)
    for a, b in zip(with_ray, local, strict=True):
        assert a.job.key == b.job.key and stable(a.report or {}) == stable(b.report or {})
    assert (tmp_path / "ray" / "tiny" / "nearest" / "default" / "4" / "map.pgm").is_file()  # files came back


def test_a_building_can_run_with_its_own_seed_only(tmp_path: Path) -> None:
    f = spec_file(tmp_path, scenarios=["random:5-6", "tiny.yaml"], seeds="5-6", seed_per_building=True)
    keys = {j.key[0:1] + j.key[3:] for j in plan(load_spec(f), f, tmp_path / "out")}
    assert keys == {("building5", 5), ("building6", 6), ("tiny", 5), ("tiny", 6)}


@pytest.mark.parametrize(
    "example", sorted((Path(__file__).resolve().parents[2] / "examples" / "sweeps").glob("*.yaml"))
)
def test_the_example_specs_are_valid(tmp_path: Path, example: Path) -> None:
    assert plan(load_spec(example), example, tmp_path)


def test_spec_errors_name_the_file(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("scenarios: [warehouse]\nseeds: '9-3'\n")
    with pytest.raises(SweepError, match=r"s\.yaml: seeds"):
        load_spec(f)
