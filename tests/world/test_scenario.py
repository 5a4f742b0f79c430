from itertools import pairwise
from pathlib import Path

import pytest
import yaml

from sarbot.world.geometry import scenario_shapes
from sarbot.world.scenario import ScenarioError, builtin_names, load_scenario, parse_scenario

WAREHOUSE = {
    "name": "t",
    "size": [6, 6],
    "obstacles": [{"shape": "box", "center": [2, 2], "size": [1, 1]}],
    "fires": [{"center": [-2, 2]}],
    "victims": [{"center": [2, -2]}],
}


def test_builtins_load() -> None:
    assert {"warehouse", "office", "hall"} <= set(builtin_names())
    for name in builtin_names():
        assert load_scenario(name).name == name


def test_warehouse_is_the_reference_world() -> None:
    s = load_scenario("warehouse")
    assert s.size == (16, 16) and s.wall_thickness == 0.2
    assert [o.center for o in s.obstacles] == [(-4, -4), (4, -4)]
    assert all(o.shape == "box" and o.size == (2, 2) for o in s.obstacles)
    assert [(f.center, f.size, f.height) for f in s.fires] == [((5, 3), (0.8, 0.8), 1.0)]
    assert [(v.center, v.radius, v.height) for v in s.victims] == [((-5, 5), 0.3, 1.2), ((3, -5), 0.3, 1.2)]
    assert s.robot.start == (0, 0, 0)


def test_office_has_doorways_in_range() -> None:
    s = load_scenario("office")
    # doorway = gap between collinear wall segments on the corridor walls
    for y in (1.0, -1.0):
        segs = sorted(
            (min(w.start[0], w.end[0]), max(w.start[0], w.end[0])) for w in s.walls if w.start[1] == w.end[1] == y
        )
        gaps = [b[0] - a[1] for a, b in pairwise(segs)]
        assert gaps and all(0.9 <= g <= 1.2 for g in gaps)
    assert len(s.fires) >= 1 and len(s.victims) >= 2 and len(s.smoke) >= 1


def test_hall_has_narrow_passages_two_fires_three_victims() -> None:
    s = load_scenario("hall")
    assert len(s.fires) == 2 and len(s.smoke) == 2 and len(s.victims) == 3
    shelves = sorted((o.center[0], o.size[0]) for o in s.obstacles if o.shape == "box" and o.center[1] == 3.0)
    gaps = [(b[0] - b[1] / 2) - (a[0] + a[1] / 2) for a, b in pairwise(shelves)]
    assert gaps and all(0.65 <= g <= 0.75 for g in gaps)


def _write(tmp_path: Path, data: object, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def test_load_by_path(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, WAREHOUSE))
    assert s.name == "t" and len(scenario_shapes(s)) == 4 + 3


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"colour": "red"}, r"s\.yaml: colour: unknown key"),
        ({"fires": [{"center": [0, 3], "flames": 2}]}, r"s\.yaml: fires\.0\.flames: unknown key"),
        ({"size": "big"}, r"s\.yaml: size"),
        ({"obstacles": [{"shape": "box", "center": [2, 2], "size": [-1, 1]}]}, r"obstacles\.0\.size\.0"),
        ({"obstacles": [{"shape": "cone", "center": [2, 2]}]}, r"obstacles\.0"),
        ({"victims": [{"center": [9, 0]}]}, r"s\.yaml: victims\.0: lies outside the walls"),
        ({"robot": {"start": [2, 2, 0]}}, r"s\.yaml: robot\.start: .* collides with obstacles\.0"),
        ({"robot": {"start": [2.9, 0, 0]}}, r"robot\.start: .*outside the walls"),
        ({"smoke": [{"center": [0, 0], "radius": 1, "density": 2}]}, r"smoke\.0\.density"),
    ],
)
def test_bad_scenarios_name_file_and_field(tmp_path: Path, patch: dict[str, object], message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_write(tmp_path, WAREHOUSE | patch))


def test_missing_file_and_unknown_name(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
    with pytest.raises(ScenarioError, match=r"unknown scenario 'moon'.*warehouse"):
        load_scenario("moon")


def test_not_a_mapping_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="mapping"):
        parse_scenario([1, 2], "x.yaml")
    p = tmp_path / "b.yaml"
    p.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match=r"b\.yaml: line 2: not valid YAML"):
        load_scenario(p)
