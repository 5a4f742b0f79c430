import math

import numpy as np
import pytest

from sarbot.core.transforms import Pose2D
from sarbot.perception.fusion import HazardTracker
from sarbot.perception.localize import Estimate, bearing


def est(kind: str, x: float, y: float) -> Estimate:
    return Estimate(kind, x, y, 2.0, 0.0, "depth")


def test_association_keeps_separate_objects_and_kinds() -> None:
    t = HazardTracker(gate_m=0.8, min_views=2)
    for dx in (0.0, 0.05, -0.04):
        t.add(est("victim", 1.0 + dx, 1.0))
        t.add(est("victim", 3.0 + dx, 1.0))  # 2 m apart: a second victim
        t.add(est("fire", 1.0 + dx, 1.0))  # same place, other kind
    hz = t.hazards()
    assert sorted((h.kind, round(h.x_m, 2)) for h in hz) == [("fire", 1.0), ("victim", 1.0), ("victim", 3.0)]
    assert all(h.views == 3 for h in hz)


def test_single_detection_is_not_a_report_and_median_resists_outliers() -> None:
    t = HazardTracker(min_views=2)
    t.add(est("fire", 5.0, 5.0))
    assert t.hazards() == []
    for x in (1.0, 1.02, 0.98, 1.6):
        t.add(est("victim", x, 0.0))
    (v,) = [h for h in t.hazards() if h.kind == "victim"]
    assert v.x_m == pytest.approx(1.01, abs=0.01)


def test_whole_views_outrank_partial_ones() -> None:
    t = HazardTracker(min_views=1)
    t.add(est("fire", 5.4, 2.7), whole=False)
    assert t.hazards()[0].x_m == pytest.approx(5.4)  # only a partial view: use it
    t.add(est("fire", 5.02, 3.0), whole=True)
    t.add(est("fire", 5.35, 2.75), whole=False)
    h = t.hazards()[0]
    assert (h.x_m, h.y_m) == pytest.approx((5.02, 3.0)) and h.views == 3


def test_views_remember_their_range() -> None:
    t = HazardTracker(min_views=1)
    t.add(est("fire", 5.12, 3.0), whole=True, frame=Pose2D(1.0, 3.0, 0.0))
    t.add(est("fire", 5.02, 3.0), whole=True, frame=Pose2D(2.5, 3.0, 0.0))
    t.add(est("fire", 5.3, 2.8), whole=False)  # placed without a frame: range unknown
    assert t.tracks[0].ranges_m[:2] == pytest.approx([4.12, 2.52]) and math.isnan(t.tracks[0].ranges_m[2])
    assert t.tracks[0].near_whole(3.0) == [1]


def test_views_cut_by_the_border_give_way_to_uncut_ones() -> None:
    """A fire smaller than the assumed size is never 'whole'; its uncut views still outrank the cut ones, whose
    centroids lean towards the image's inside (the tiny world's fire: 1.3 cm from uncut views, 13 cm mixed)."""
    t = HazardTracker(min_views=1)
    for x in (1.64, 1.65, 1.66):
        t.add(est("fire", x, -1.0), whole=False, cut=True)
    assert t.hazards() == []  # only cut views: a lead for the mission, not a report
    assert t.tracks[0].position(robust=True) == pytest.approx((1.65, -1.0))
    for x in (1.80, 1.81):
        t.add(est("fire", x, -1.1), whole=False, cut=False)
    for x in (1.63, 1.64, 1.65):
        t.add(est("fire", x, -1.0), whole=False, cut=True)
    h = t.hazards()[0]
    assert (h.x_m, h.y_m) == pytest.approx((1.805, -1.1)) and h.views == 8


def test_smoke_has_a_wider_gate_than_solid_hazards() -> None:
    """Views of one 2 m wide smoke column 1.2 m apart are one track; two victims 1.2 m apart stay two."""
    t = HazardTracker(gate_m=0.8, min_views=1, smoke_gate_m=1.5)
    for kind in ("smoke", "victim"):
        t.add(est(kind, 0.0, 0.0))
        t.add(est(kind, 1.2, 0.0))
    assert sorted(h.kind for h in t.hazards()) == ["smoke", "victim", "victim"]
    assert HazardTracker(gate_m=0.8).gate("smoke") == 0.8  # the same gate unless asked


def test_the_default_smoke_gate_keeps_a_wide_column_one_track() -> None:
    """The hall's 2.4 m columns: estimates from opposite sides 1.7 m apart are one smoke track with the
    perception node's default gate (1.5 m made two, one of them a false report)."""
    from sarbot.perception.node import PerceptionParams

    t = HazardTracker(gate_m=0.8, min_views=1, smoke_gate_m=PerceptionParams().smoke_gate_m)
    t.add(est("smoke", 0.0, 0.0))
    t.add(est("smoke", 1.7, 0.0))
    assert len(t.hazards()) == 1


def test_bearing_sign_convention() -> None:
    # a pixel right of the centre lies at a smaller bearing than the heading (angles grow to the left)
    assert bearing(639.0, 640, 1.0, 0.0) < 0.0 < bearing(0.0, 640, 1.0, 0.0)
    assert bearing(319.5, 640, 1.0, 0.3) == pytest.approx(0.3)


def test_smoke_is_placed_where_its_bearing_rays_cross() -> None:
    from sarbot.perception.localize import Estimate

    target = np.array([4.0, 2.0])
    tr = HazardTracker(gate_m=0.8, min_views=2)

    def ray_from(ox: float, oy: float) -> Estimate:
        d = (target - [ox, oy]) / np.linalg.norm(target - [ox, oy])
        p = np.array([ox, oy]) + 2.0 * d  # provisional point at a nominal 2 m
        return Estimate("smoke", float(p[0]), float(p[1]), 2.0, 0.0, "bearing", (ox, oy))

    tr.add(ray_from(0.0, 0.0))
    assert tr.hazards() == []  # one ray: no position yet
    tr.add(ray_from(0.0, 0.0))
    assert tr.hazards() == []  # two rays from one place: parallel, still unobservable
    tr.add(ray_from(4.0, -2.0))
    (h,) = tr.hazards()
    assert h.kind == "smoke"
    assert h.views == 3
    assert math.hypot(h.x_m - 4.0, h.y_m - 2.0) < 1e-6
    tr.add(ray_from(8.0, 0.0))  # a third viewpoint's ray passes through the estimate: same track
    assert len(tr.tracks) == 1


def smoke_ray(target: tuple[float, float], ox: float, oy: float) -> Estimate:
    d = (np.asarray(target) - [ox, oy]) / np.linalg.norm(np.asarray(target) - [ox, oy])
    p = np.array([ox, oy]) + 2.0 * d  # provisional point at a nominal 2 m
    return Estimate("smoke", float(p[0]), float(p[1]), 2.0, 0.0, "bearing", (ox, oy))


def test_smoke_whose_rays_pass_by_a_fire_is_placed_at_the_fire_once() -> None:
    # a wide column around a fire in a corner: box-centre rays pass 0.1-0.6 m from the fire's centre, and the
    # column gave two tracks (a narrow gate here); with the rule: one smoke report, at the fire
    def tracker(source_gate: float) -> HazardTracker:
        tr = HazardTracker(gate_m=0.8, min_views=2, smoke_gate_m=0.3, smoke_source_gate_m=source_gate)
        tr.add(Estimate("fire", 8.47, -5.52, 2.0, 0.0, "depth"))
        tr.add(Estimate("fire", 8.52, -5.49, 2.0, 0.0, "depth"))
        tr.add(smoke_ray((8.5, -5.1), 5.0, -5.0))
        tr.add(smoke_ray((8.6, -5.0), 8.0, -3.0))  # crosses the first: one track, triangulated near (8.5, -5.1)
        tr.add(smoke_ray((8.3, -5.95), 5.0, -5.8))  # passes 0.8 m from it: a second track
        tr.add(smoke_ray((8.3, -6.0), 5.0, -5.85))  # nearly parallel to the last: unobservable
        assert len([t for t in tr.tracks if t.kind == "smoke"]) == 2
        return tr

    smoke = [h for h in tracker(1.0).hazards() if h.kind == "smoke"]
    (f,) = [h for h in tracker(1.0).hazards() if h.kind == "fire"]
    assert len(smoke) == 1 and smoke[0].views == 4 and (smoke[0].x_m, smoke[0].y_m) == (f.x_m, f.y_m)
    # without the rule the first track is placed where its rays cross, and the second has no position yet
    (off,) = [h for h in tracker(0.0).hazards() if h.kind == "smoke"]
    assert off.views == 2 and 0.05 < math.hypot(off.x_m - f.x_m, off.y_m - f.y_m) < 0.5


def test_smoke_far_from_every_fire_is_placed_by_its_rays() -> None:
    tr = HazardTracker(gate_m=0.8, min_views=2, smoke_source_gate_m=1.0)
    tr.add(Estimate("fire", -3.0, 0.0, 2.0, 0.0, "depth"))
    tr.add(Estimate("fire", -3.0, 0.0, 2.0, 0.0, "depth"))
    tr.add(smoke_ray((4.0, 2.0), 0.0, 0.0))  # the rays pass 3 m (behind the first origin) and 7 m from the fire
    tr.add(smoke_ray((4.0, 2.0), 4.0, -2.0))
    (s,) = [h for h in tr.hazards() if h.kind == "smoke"]
    assert math.hypot(s.x_m - 4.0, s.y_m - 2.0) < 1e-6


def test_smoke_at_no_fire_needs_more_views_than_smoke_at_a_fire() -> None:
    """A smoke report with no fire at its source needs ``smoke_alone_min_views``: the detector's smoke false
    alarms (a thin wall seen edge-on in a random office) gave tracks of 4-8 views, real columns 15-95."""

    def tracker(views: int) -> HazardTracker:
        tr = HazardTracker(gate_m=0.8, min_views=2, smoke_source_gate_m=1.0, smoke_alone_min_views=10)
        tr.add(Estimate("fire", -3.0, 0.0, 2.0, 0.0, "depth"))
        tr.add(Estimate("fire", -3.0, 0.0, 2.0, 0.0, "depth"))
        for k in range(views):  # rays at a column 7 m from the fire, from viewpoints spread along a line
            tr.add(smoke_ray((4.0, 2.0), -1.0 + 0.5 * k, -2.0))
        for k in range(3):  # and the fire's own smoke, 3 views
            tr.add(smoke_ray((-3.0, 0.2), -1.0, -2.0 + 0.8 * k))
        return tr

    for views, reported in ((9, False), (10, True)):
        smoke = [h for h in tracker(views).hazards() if h.kind == "smoke"]
        at_fire = [h for h in smoke if (h.x_m, h.y_m) == (-3.0, 0.0)]
        assert len(at_fire) == 1 and at_fire[0].views == 3  # smoke at its fire: min_views is enough
        alone = [h for h in smoke if h not in at_fire]
        assert len(alone) == int(reported)
        if reported:
            assert math.hypot(alone[0].x_m - 4.0, alone[0].y_m - 2.0) < 1e-6


def test_tracks_of_one_object_merge_once_they_meet() -> None:
    t = HazardTracker(gate_m=0.8, min_views=2, robust=False)
    t.add(est("fire", 0.0, 0.0))
    t.add(est("fire", 1.0, 0.0))  # 1 m off: a second track for now
    assert len(t.tracks) == 2
    t.add(est("fire", 0.5, 0.0))  # joins the first (0.5 m); its mean (0.25) is now within 0.8 m of the second
    assert len(t.tracks) == 1
    assert t.tracks[0].xs == [0.0, 0.5, 1.0]


def test_cut_only_tracks_are_leads_not_reports() -> None:
    t = HazardTracker(gate_m=0.8, min_views=2)
    for _ in range(3):
        t.add(est("victim", 1.0, 1.0), whole=False, cut=True)
    assert t.hazards() == []
    t.add(est("victim", 1.0, 1.0), whole=True, cut=False)
    assert len(t.hazards()) == 1


def test_reanchor_moves_views_with_their_keyframe_and_merges_tracks() -> None:
    """Views hang on the SLAM keyframe they were taken from: when the graph moves that keyframe (a loop closure),
    the views follow it rigidly; views without an anchor stay where they were."""
    from sarbot.core.messages import PoseAnchor
    from sarbot.core.transforms import Pose2D

    kf_before = {0: Pose2D(0.0, 0.0, 0.0), 1: Pose2D(2.0, 0.0, 0.3)}
    kf_after = {0: Pose2D(0.0, 0.0, 0.0), 1: Pose2D(2.1, -0.2, 0.25)}
    t = HazardTracker(gate_m=0.8, min_views=1)
    # the victim seen from a pose 0.5 m ahead of keyframe 1, at 1.5 m straight ahead of it
    off = Pose2D(0.5, 0.0, 0.0)
    frame = kf_before[1].compose(off)
    truth_local = np.array([[1.5, 0.0]])
    x, y = frame.transform_points(truth_local)[0]
    t.add(est("victim", x, y), frame=frame, anchor=PoseAnchor(1, off))
    t.add(est("fire", 4.0, 4.0))  # no anchor
    # a smoke ray from keyframe 1's pose, pointing along its heading
    o = kf_before[1]
    ray_est = Estimate(
        "smoke", o.x + 2 * math.cos(o.theta), o.y + 2 * math.sin(o.theta), 2.0, o.theta, "bearing", (o.x, o.y)
    )
    t.add(ray_est, frame=o, anchor=PoseAnchor(1, Pose2D.identity()))

    t.reanchor(lambda a: kf_after[a.keyframe].compose(a.offset))
    victim = next(tr for tr in t.tracks if tr.kind == "victim")
    expected = kf_after[1].compose(off).transform_points(truth_local)[0]
    assert (victim.xs[0], victim.ys[0]) == pytest.approx(tuple(expected), abs=1e-9)
    fire = next(tr for tr in t.tracks if tr.kind == "fire")
    assert (fire.xs[0], fire.ys[0]) == (4.0, 4.0)
    smoke = next(tr for tr in t.tracks if tr.kind == "smoke")
    n = kf_after[1]
    assert smoke.rays[0] == pytest.approx((n.x, n.y, math.cos(n.theta), math.sin(n.theta)), abs=1e-9)
    # re-anchoring starts from the original views: a second call with the old poses restores them
    t.reanchor(lambda a: kf_before[a.keyframe].compose(a.offset))
    assert (victim.xs[0], victim.ys[0]) == pytest.approx((x, y), abs=1e-9)

    # two tracks of one victim, apart only because one view's pose was off, become one once re-placed
    t2 = HazardTracker(gate_m=0.5, min_views=1)
    t2.add(est("victim", 1.0, 1.0))
    wrong = Pose2D(1.0, 0.0, 0.0)  # the online pose, 1 m off in x; the keyframe really sits at the origin
    t2.add(est("victim", 2.0, 1.0), frame=wrong, anchor=PoseAnchor(0, Pose2D.identity()))
    assert len(t2.tracks) == 2
    t2.reanchor(lambda a: Pose2D.identity().compose(a.offset))
    assert len(t2.tracks) == 1 and t2.tracks[0].xs == pytest.approx([1.0, 1.0])


def test_rays_distance_matches_the_single_ray_function() -> None:
    from sarbot.perception.triangulate import ray_distance, rays_distance

    rng = np.random.default_rng(3)
    for _ in range(20):
        o, a, p = rng.normal(size=2), rng.uniform(-math.pi, math.pi), rng.normal(size=2) * 3
        d = np.array([math.cos(a), math.sin(a)])
        assert rays_distance(p, np.array([[*o, *d]]))[0] == pytest.approx(ray_distance(p, o, d))
