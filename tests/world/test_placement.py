"""Where a team starts: the scenario's own starts, or the placement rule beside one start."""

import math

import pytest

from sarbot.world.placement import SPACING_M, team_starts
from sarbot.world.scenario import ScenarioError, load_scenario, parse_scenario, start_problems

ROOM = {"name": "room", "size": [6, 5], "robot": {"start": [-1.5, -1.0, 0.5]}}


def test_one_robot_stands_at_the_start() -> None:
    scn = parse_scenario(ROOM, "room.yaml")
    assert team_starts(scn, 1) == [(-1.5, -1.0, 0.5)]


@pytest.mark.parametrize("n", [2, 3, 5])
def test_rule_places_robots_free_apart_and_beside_first(n: int) -> None:
    scn = load_scenario("warehouse")
    starts = team_starts(scn, n)
    assert len(starts) == n and starts[0] == tuple(scn.robot.start)
    for k, (x, y, yaw) in enumerate(starts):
        assert not start_problems("robot", (x, y, yaw), scn)
        assert yaw == scn.robot.start[2]
        for ox, oy, _ in starts[:k]:
            assert math.hypot(x - ox, y - oy) >= SPACING_M - 1e-6
    # the first teammates stand beside robot 0 (the start faces +x: beside is along y), left first
    x1, y1, _ = starts[1]
    assert abs(x1 - starts[0][0]) < 1e-6 and y1 > starts[0][1]
    assert team_starts(scn, n) == starts  # deterministic


def test_rule_goes_around_obstacles_and_stays_in_the_start_room() -> None:
    walled = ROOM | {
        "robot": {"start": [-2.4, 0.0, 0.0]},
        # a wall just left of the start and a box just right: the teammates go behind or ahead
        "walls": [{"start": [-3.0, 0.45], "end": [-1.0, 0.45], "thickness": 0.1}],
        "obstacles": [{"shape": "box", "center": [-2.4, -0.8], "size": [0.6, 0.4]}],
    }
    scn = parse_scenario(walled, "walled.yaml")
    starts = team_starts(scn, 3)
    for x, y, yaw in starts:
        assert not start_problems("robot", (x, y, yaw), scn)
        assert y < 0.45  # never behind the wall, in the other room


def test_scenario_robots_list_gives_the_starts() -> None:
    spec = ROOM | {"robots": [{"start": [-1.5, -1.0, 0.5]}, {"start": [1.5, 1.0, 3.0]}]}
    del spec["robot"]
    scn = parse_scenario(spec, "team.yaml")
    assert scn.robot.start == (-1.5, -1.0, 0.5)  # robot 0 is the list's first
    assert team_starts(scn, 2) == [(-1.5, -1.0, 0.5), (1.5, 1.0, 3.0)]
    assert team_starts(scn, 1) == [(-1.5, -1.0, 0.5)]
    with pytest.raises(ScenarioError, match="names 2 starts, 3 robots"):
        team_starts(scn, 3)


def test_bad_team_starts_name_their_field() -> None:
    clash = ROOM | {"robots": [{"start": [-1.5, -1.0, 0.5]}, {"start": [-1.3, -1.0, 0.0]}]}
    with pytest.raises(ScenarioError, match=r"robots\.1\.start: .* collides with the robot at robots\.0\.start"):
        parse_scenario(clash, "team.yaml")
    outside = ROOM | {"robots": [{"start": [-1.5, -1.0, 0.5]}, {"start": [9.0, 0.0, 0.0]}]}
    with pytest.raises(ScenarioError, match=r"robots\.1\.start: .*outside the walls"):
        parse_scenario(outside, "team.yaml")
    differ = ROOM | {"robots": [{"start": [1.0, 1.0, 0.0]}]}
    with pytest.raises(ScenarioError, match=r"robot and robots\.0 give different starts"):
        parse_scenario(differ, "team.yaml")


def test_too_many_robots_for_a_tiny_room_is_an_error() -> None:
    tiny = {"name": "closet", "size": [1.4, 1.4], "robot": {"start": [0.0, 0.0, 0.0]}}
    scn = parse_scenario(tiny, "closet.yaml")
    with pytest.raises(ScenarioError, match="room for 1 robots"):
        team_starts(scn, 2)
