"""The two warehouse victims are reported as two hazards over a scripted drive past both (SLAM pose,
camera at 2 Hz, the whole perception node), each close to its true centre.

The same frames go to a second node placed with the true pose (the check's ground truth), which isolates the
perception's own error from the SLAM's (``sarbot.runners.drive_check``)."""

import numpy as np
import pytest

from sarbot.runners.drive_check import WAREHOUSE_DRIVES, drive_with_perception
from sarbot.world.scenario import load_scenario

VICTIMS = [(-5.0, 5.0), (3.0, -5.0)]


@pytest.mark.parametrize(
    ("drive", "limit_m"),
    [
        # measured over robots 1-12 (benchmarks/perception.py --drives 12): SLAM pose 0.2-2.7 cm; robot 3: 2.2 / 0.2
        ("walls", 0.05),
        # robot 3 (the worst of 1-6): SLAM pose 1.5 / 7.3 cm. The second victim is seen after some 50 s in the open
        # middle with no return in range, where the pose rests on odometry and this robot's gyro bias (0.010 deg/s,
        # a 2-sigma draw) has turned its heading 0.6 degrees: the sensors' limit, not the perception's
        ("open", 0.08),
    ],
)
def test_two_victims_two_hazards_over_a_drive(drive: str, limit_m: float) -> None:
    result = drive_with_perception(load_scenario("warehouse"), WAREHOUSE_DRIVES[drive], np.random.default_rng(3))
    assert result.completed
    for true_pose, limit in ((True, 0.05), (False, limit_m)):
        victims = [h for h in (result.hazards_true_pose if true_pose else result.hazards) if h.kind == "victim"]
        assert len(victims) == 2  # two victims stay two hazards, nothing else is reported as one
        errors = result.errors_m("victim", VICTIMS, true_pose=true_pose)
        assert max(errors) <= limit, errors
