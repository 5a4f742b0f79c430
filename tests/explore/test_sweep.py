"""``sweep``: gain (the walls' far side not counted) while the open space lasts, then the tour, for good."""

import numpy as np

from sarbot.core.transforms import Pose2D
from sarbot.explore.strategies import Context, make_strategy
from sarbot.explore.sweep import SweepThenTour
from sarbot.nav.costmap import build_costmap
from tests.explore.test_tour import corridor_with_a_pocket_behind


def context() -> Context:
    grid = corridor_with_a_pocket_behind()
    pose = Pose2D(3.0, 1.0, 0.0)  # facing the long stretch, 2 m from the pocket behind
    return Context(grid, build_costmap(grid, 0.23, 0.8, 4.0), pose, 0.0, np.random.default_rng(0), 3.5)


def test_sweeps_like_gain_while_a_large_gain_is_left_then_tours_for_good() -> None:
    ctx = context()
    sweep = make_strategy("sweep", {"sweep_until_m2": 1.0})
    assert isinstance(sweep, SweepThenTour)
    gain = make_strategy("gain", {"behind_walls_weight": 0.0}).choose(ctx)
    goal = sweep.choose(ctx)
    assert goal is not None and gain is not None and goal.xy == gain.xy and goal.xy[0] > 10.0  # ahead
    assert sweep.sweeping and sweep.sweep.max_gain_m2 >= 1.0
    # nothing left with that much unknown area in range: the tour's goal, the pocket first
    done = make_strategy("sweep", {"sweep_until_m2": 100.0})
    assert isinstance(done, SweepThenTour)
    goal = done.choose(ctx)
    tour = make_strategy("tour").choose(ctx)
    assert goal is not None and tour is not None and goal.xy == tour.xy and goal.xy[0] < 1.5
    assert not done.sweeping
    done.sweep_until_m2 = 0.0  # the switch is for good
    again = done.choose(ctx)
    assert again is not None and again.xy[0] < 1.5 and not done.sweeping
