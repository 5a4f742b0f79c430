"""Random buildings (``sarbot.world.generate``): valid, reproducible, and every hazard reachable and seen."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sarbot.world.generate import LAYOUTS, random_building, reachability
from sarbot.world.geometry import Shape2D, scenario_shapes
from sarbot.world.scenario import BoxObstacle, Scenario, Wall, check_geometry, load_scenario, scenario_yaml


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(LAYOUTS))
@example(3485, "offices")  # its first victim found no spot at 0.8 m clearance
@example(1603, "offices")  # a small building: its first fire's only spot lay where the random tries missed it
@example(1651, "rubble")  # a victim 0.53 m from the fire's covering circle, 0.63 m from its box
def test_every_building_is_valid_reachable_and_seen(seed: int, layout: str) -> None:
    scn = random_building(np.random.default_rng(seed), "b", layout)
    assert check_geometry(scn) == []
    assert len(scn.fires) >= 1 and len(scn.victims) >= 1
    r = reachability(scn)
    # the robot reaches most of the floor, and no free space lies out of its reach (a sealed room, a narrow gap)
    assert r.reachable_m2 > 0.5 * scn.size[0] * scn.size[1] and r.unreachable_free_m2 == 0.0
    assert max(r.hazard_distance_m) <= 0.5  # each fire and victim can be driven up to
    shapes = [s for s in scenario_shapes(scn) if s.solid]
    for h in [s for s in shapes if s.kind in ("fire", "victim")]:  # hazards stand clear of everything else
        x, y = _outline(h)
        gap = min(float(s.distances(x, y).min()) for s in shapes if s is not h)
        assert gap >= 0.55, (h.field, gap)  # surface to surface (not a fire's covering circle)


def _outline(s: Shape2D, n: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Points on a shape's outline (a box's four sides, a circle's rim)."""
    if s.geom == "circle":
        a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        return s.cx + s.radius * np.cos(a), s.cy + s.radius * np.sin(a)
    t = np.linspace(-1.0, 1.0, n // 4)
    lx = np.concatenate([t * s.hx, t * s.hx, np.full_like(t, s.hx), np.full_like(t, -s.hx)])
    ly = np.concatenate([np.full_like(t, s.hy), np.full_like(t, -s.hy), t * s.hy, t * s.hy])
    c, sn = math.cos(s.yaw), math.sin(s.yaw)
    return s.cx + c * lx - sn * ly, s.cy + sn * lx + c * ly


def test_same_seed_same_building_and_the_yaml_round_trips(tmp_path) -> None:
    a = random_building(np.random.default_rng(7), "b7")
    assert a == random_building(np.random.default_rng(7), "b7")
    assert a != random_building(np.random.default_rng(8), "b7")
    path = tmp_path / "b7.yaml"
    path.write_text(scenario_yaml(a, "a header\non two lines"))
    assert path.read_text().startswith("# a header\n# on two lines\n")
    assert load_scenario(path) == a


def test_offices_have_doorways_into_every_room() -> None:
    scn = random_building(np.random.default_rng(3), "b", "offices")
    assert scn.walls and all(isinstance(w, Wall) for w in scn.walls)
    r = reachability(scn)
    assert r.unreachable_free_m2 == 0.0
    # closing every gap in the corridor walls leaves rooms the robot cannot reach: the doorways are what open them
    ys = sorted({w.start[1] for w in scn.walls if w.start[1] == w.end[1]})
    hx = scn.size[0] / 2
    closed = scn.model_copy(update={"walls": [*scn.walls, *(Wall(start=(-hx, y), end=(hx, y)) for y in ys)]})
    assert reachability(closed).reachable_m2 < 0.5 * r.reachable_m2


def test_reachability_finds_a_sealed_room_and_a_narrow_gap() -> None:
    scn = Scenario(name="t", size=(8.0, 6.0))
    assert reachability(scn).unreachable_free_m2 == 0.0
    sealed = scn.model_copy(update={"walls": [Wall(start=(1.0, -3.1), end=(1.0, 3.1))]})
    # the far room (x 1.05..3.9, y +-2.9) but the strip within 0.6 m of the closest centres (x <= 0.64)
    assert reachability(sealed).unreachable_free_m2 == pytest.approx((3.9 - 1.24) * 5.8, rel=0.03)
    # a 0.4 m gap between two boxes: too narrow for the robot (0.52 m across its clearance circle)
    gap = scn.model_copy(
        update={
            "obstacles": [
                BoxObstacle(shape="box", center=(2.0, 0.0), size=(1.0, 1.0)),
                BoxObstacle(shape="box", center=(3.4, 0.0), size=(1.0, 1.0)),
            ]
        }
    )
    assert 0.0 < reachability(gap).unreachable_free_m2 < 0.5


@pytest.mark.parametrize("seed", range(8))
def test_rubble_has_nothing_at_right_angles_inside(seed: int) -> None:
    scn = random_building(np.random.default_rng(seed), "r", "rubble")
    angles = [math.degrees(math.atan2(w.end[1] - w.start[1], w.end[0] - w.start[0])) % 90.0 for w in scn.walls]
    assert len(scn.walls) >= 14  # the round room's sides at least
    # every interior wall lies off the outer walls' axes (the 16-gon's sides at 11.25 + k 22.5 deg)
    assert all(min(a, 90.0 - a) > 4.0 for a in angles)
    box_yaws = [o.yaw % (math.pi / 2) for o in scn.obstacles if isinstance(o, BoxObstacle)]
    assert box_yaws and any(0.05 < y < math.pi / 2 - 0.05 for y in box_yaws)


@pytest.mark.parametrize(
    ("layout", "size"), [("offices", (20.0, 30.0)), ("hall", (30.0, 20.0)), ("rubble", (24.0, 24.0))]
)
def test_a_building_of_a_given_size_is_valid_and_fuller(layout: str, size: tuple[float, float]) -> None:
    scn = random_building(np.random.default_rng(2), "b", layout, size)
    assert scn.size == size and check_geometry(scn) == []
    r = reachability(scn)
    assert r.reachable_m2 > 0.5 * size[0] * size[1] and r.unreachable_free_m2 == 0.0
    assert max(r.hazard_distance_m) <= 0.5
    small = random_building(np.random.default_rng(2), "b", layout)
    assert len(scn.obstacles) > len(small.obstacles)  # more floor, more clutter
    if layout == "offices":  # wings off a spine: several corridors' worth of walls
        assert len(scn.walls) > 2 * len(small.walls)


def test_size_limits() -> None:
    with pytest.raises(ValueError, match="size: sides must lie in 8-120 m"):
        random_building(np.random.default_rng(1), "b", "hall", (4.0, 40.0))
