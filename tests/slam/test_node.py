"""SlamNode on synthetic scans: loop-closure gating in a corridor that fixes heading but not position."""

import math

import numpy as np

from sarbot.core.messages import Odometry
from sarbot.core.transforms import Pose2D
from sarbot.slam.config import SlamConfig
from sarbot.slam.node import SlamNode
from sarbot.world.geometry import Shape2D

from .conftest import scan_at


def corridor() -> list[Shape2D]:
    """Two bare walls 2 m apart and 40 m long: seen from inside with a 3.5 m LiDAR, every stretch looks alike."""
    return [
        Shape2D("wall", "n", "box", 0.0, 1.0, 1.0, hx=20.0, hy=0.05),
        Shape2D("wall", "s", "box", 0.0, -1.0, 1.0, hx=20.0, hy=0.05),
    ]


def drive(config: SlamConfig, map_every: int = 0) -> SlamNode:
    """8 m along the corridor, a U-turn, 8 m back: the way back revisits every place (reading the map every
    ``map_every`` scans, as a mission does)."""
    shapes = corridor()
    rng = np.random.default_rng(5)
    path = [Pose2D(0.05 * k, 0.0, 0.0) for k in range(161)]
    turn = [Pose2D(8.0, 0.0, math.pi * k / 20) for k in range(1, 21)]
    back = [Pose2D(8.0 - 0.05 * k, 0.0, math.pi) for k in range(1, 161)]
    slam = SlamNode(config)
    for t, p in enumerate(path + turn + back):
        scan = scan_at(p, shapes, rng, stamp=0.2 * t)
        slam.process(scan, Odometry(0.2 * t, p, 0.0, 0.0))
        if map_every and t % map_every == 0:
            slam.map()
    return slam


def test_a_closure_that_cannot_fix_position_is_not_added() -> None:
    gated = drive(SlamConfig())
    assert gated.rejected_closures >= 1
    assert gated.loop_closures == 0
    # without the gates the same look-alike matches pass the score, chi-square and confirmation tests
    ungated = drive(SlamConfig(loop_max_sigma_xy_m=100.0, loop_max_ambiguity=1.0))
    assert ungated.loop_closures >= 1
    # the ambiguity gate alone stops them too: each has a rival pose along the corridor that scores as well
    assert drive(SlamConfig(loop_max_sigma_xy_m=100.0)).loop_closures == 0


def test_rate_limited_rebuilds_end_in_the_same_fresh_map() -> None:
    """With map rebuilds deferred after loop closures, the map read with ``fresh=True`` is the full rebuild from
    the optimised keyframes: the same grid as with immediate rebuilds."""
    base = SlamConfig(
        loop_max_sigma_xy_m=100.0, loop_max_ambiguity=1.0
    )  # the corridor's look-alike closures: closures to rebuild for
    eager = drive(base.model_copy(update={"map_rebuild_min_keyframes": 0}))
    lazy = drive(base.model_copy(update={"map_rebuild_min_keyframes": 1000}))
    assert eager.loop_closures >= 1 and lazy.loop_closures == eager.loop_closures
    stale = lazy.map()  # not rebuilt: the scans since the closures went into the old map
    assert lazy._map_dirty
    fresh = lazy.map(fresh=True)
    assert not lazy._map_dirty
    reference = eager.map(fresh=True)
    assert fresh.data.shape == reference.data.shape
    assert np.array_equal(fresh.data, reference.data)
    assert stale.data.shape[0] > 0


def test_rebuilds_on_a_second_thread_end_in_the_same_fresh_map() -> None:
    """Rebuilt on a second thread, the map swaps in at the next read; the SLAM itself (its poses) does not
    depend on it, and the final map is the same grid as with rebuilds on the main thread."""
    base = SlamConfig(loop_max_sigma_xy_m=100.0, loop_max_ambiguity=1.0, map_rebuild_min_keyframes=2)
    sync = drive(base.model_copy(update={"map_rebuild_async": False}), map_every=3)
    threaded = drive(base.model_copy(update={"map_rebuild_async": True}), map_every=3)
    assert threaded.rebuilds >= 2 and threaded.rebuilds == sync.rebuilds
    assert threaded.pose == sync.pose
    assert threaded.thread_cpu_s > 0 and sync.thread_cpu_s == 0
    during = threaded.map()
    assert during.data.shape[0] > 0
    final, reference = threaded.map(fresh=True), sync.map(fresh=True)
    assert np.array_equal(final.data, reference.data)
