"""Loop-closure gating: a large correction that the small-correction closures just added rule out is rejected."""

from types import SimpleNamespace
from typing import Any

from sarbot.slam.config import SlamConfig
from sarbot.slam.loop_closure import LoopCloser


def _closer(travelled_m: list[float]) -> LoopCloser:
    node: Any = SimpleNamespace(config=SlamConfig(), keyframes=[SimpleNamespace(travelled_m=t) for t in travelled_m])
    return LoopCloser(node)


def test_a_large_correction_right_after_a_pinning_closure_is_ruled_out() -> None:
    closer = _closer([0.2 * k for k in range(100)])
    horizon = 12
    assert not closer._contradicts_recent(50, (0.78, 0.0, 0.0), horizon)  # nothing pinned: the old gates decide
    closer._pinned.append(45)  # a closure at keyframe 45 held the robot where it was (1 m of path before 50)
    assert closer._contradicts_recent(50, (0.78, 0.0, 0.0), horizon)
    assert closer._contradicts_recent(50, (0.0, 0.0, 0.2), horizon)  # heading alike
    # what the short chain since the pin can have drifted is allowed: 8 cm + 1 cm per metre
    assert not closer._contradicts_recent(50, (0.085, 0.0, 0.0), horizon)
    # a pin long before (beyond two horizons) says nothing about now
    assert not closer._contradicts_recent(45 + 2 * horizon + 1, (0.78, 0.0, 0.0), horizon)
