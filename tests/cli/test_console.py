"""The mission's console lines: a hazard is printed once when new, again only when it moves by more than its
uncertainty."""

import numpy as np

from sarbot.cli.console import MIN_MOVE_M, HazardLog, uncertainty_m
from sarbot.core.messages import Hazard


def hz(kind: str, x: float, y: float, views: int = 3, sd_m: float = 0.02) -> Hazard:
    return Hazard(kind, x, y, views, np.diag([sd_m**2, sd_m**2]))  # type: ignore[arg-type]


def test_a_hazard_is_printed_once_then_only_when_it_moves_beyond_its_uncertainty() -> None:
    log = HazardLog()
    first = log.update(10.0, [hz("fire", 5.0, 3.0), hz("victim", -5.0, 5.0)])
    assert len(first) == 2 and "new fire" in first[0] and "new victim" in first[1]
    assert log.update(11.0, [hz("fire", 5.01, 3.0), hz("victim", -5.0, 5.02)]) == []  # within the uncertainty
    moved = log.update(12.0, [hz("victim", -5.0, 5.3), hz("fire", 5.01, 3.0)])
    assert len(moved) == 1 and "victim moved to" in moved[0] and "30 cm" in moved[0]
    assert log.update(13.0, [hz("victim", -5.0, 5.3), hz("fire", 5.01, 3.0)]) == []  # measured from the last line


def test_a_second_hazard_of_a_kind_far_away_is_new_and_kinds_never_mix() -> None:
    log = HazardLog()
    log.update(1.0, [hz("victim", 0.0, 0.0)])
    lines = log.update(2.0, [hz("victim", 0.0, 0.0), hz("victim", 3.0, 0.0), hz("fire", 0.1, 0.0)])
    assert [ln.split()[3] for ln in lines] == ["victim", "fire"] and all("new" in ln for ln in lines)


def test_the_uncertainty_is_the_standard_error_with_a_floor() -> None:
    assert uncertainty_m(hz("fire", 0, 0, views=4, sd_m=0.4)) == np.float64(0.2)
    assert uncertainty_m(hz("fire", 0, 0, views=4, sd_m=0.01)) == MIN_MOVE_M
    assert uncertainty_m(Hazard("fire", 0, 0, 1)) == MIN_MOVE_M  # one view: no spread known
