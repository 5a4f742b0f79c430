"""Where a team starts: the scenario's own starts, or robots placed beside its single start by one rule.

The rule (``sarbot run --robots N`` on a scenario that names one start): robot 0 stands at the start; each further
robot takes the first free slot on a lattice in the start's frame, ``spacing_m`` apart, nearest to the start
first (beside it, left before right, then the rows behind it, then ahead), with the start's heading. A slot is
free when a robot there touches nothing (:func:`~sarbot.world.scenario.start_problems`), stands ``spacing_m`` from
every robot placed before it, and can drive to robot 0: both lie in one connected piece of the floor that a robot's
clearance disc fits through.
"""

from __future__ import annotations

import math

from scipy import ndimage

from sarbot.core.grid import FREE, distance_to
from sarbot.world.geometry import ROBOT_CLEARANCE_RADIUS_M, rasterize
from sarbot.world.scenario import Scenario, ScenarioError, start_problems

Start = tuple[float, float, float]
SPACING_M = 0.7  # between robots' centres: two Waffles' clearance discs and a gap


def _slots(rings: int) -> list[tuple[int, int]]:
    """Lattice offsets (ahead, left) in spacing units, nearest first; at one distance beside before behind
    before ahead, left before right."""
    cells = [(a, b) for a in range(-rings, rings + 1) for b in range(-rings, rings + 1) if (a, b) != (0, 0)]
    return sorted(cells, key=lambda ab: (math.hypot(*ab), abs(ab[0]), ab[0] > 0, -ab[1]))


def team_starts(scenario: Scenario, robots: int, spacing_m: float = SPACING_M) -> list[Start]:
    """The starts of ``robots`` robots (robot 0 first): the scenario's ``robots`` when it names at least that
    many (its first ones), else robot 0 at ``robot.start`` and the rest by the rule above."""
    if robots < 1:
        raise ScenarioError(f"robots: at least 1, got {robots}")
    if scenario.robots:
        if len(scenario.robots) < robots:
            raise ScenarioError(
                f"{scenario.name}: robots names {len(scenario.robots)} starts, {robots} robots asked for"
            )
        return [tuple(r.start) for r in scenario.robots[:robots]]  # type: ignore[misc]
    first: Start = tuple(scenario.robot.start)  # type: ignore[assignment]
    starts = [first]
    if robots == 1:
        return starts
    truth = rasterize(scenario)
    room = distance_to(truth.data != FREE) * truth.resolution_m >= ROBOT_CLEARANCE_RADIUS_M
    labels, _ = ndimage.label(room)

    def piece(x: float, y: float) -> int:
        i, j = (int(v) for v in truth.world_to_cell(x, y))
        return int(labels[j, i]) if 0 <= j < labels.shape[0] and 0 <= i < labels.shape[1] else 0

    home = piece(first[0], first[1])
    x0, y0, yaw = first
    c, s = math.cos(yaw), math.sin(yaw)
    rings = max(2, math.ceil(math.sqrt(robots)) + 1)
    while len(starts) < robots and rings * spacing_m < max(scenario.size):
        for a, b in _slots(rings):
            if len(starts) == robots:
                break
            x, y = x0 + spacing_m * (a * c - b * s), y0 + spacing_m * (a * s + b * c)
            if any(math.hypot(x - px, y - py) < spacing_m - 1e-9 for px, py, _ in starts):
                continue
            if home and piece(x, y) != home:
                continue
            if not start_problems("robot", (x, y, yaw), scenario):
                starts.append((round(x, 4), round(y, 4), yaw))
        rings *= 2
    if len(starts) < robots:
        raise ScenarioError(
            f"{scenario.name}: room for {len(starts)} robots near robot.start {first[:2]}, {robots} asked for: "
            "give their starts as robots: [{start: [x, y, yaw]}, ...]"
        )
    return starts
