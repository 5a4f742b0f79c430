"""Range kernels of hazard localization on synthetic depth images (exact ray casting in plan view)."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sarbot.core.messages import Detection
from sarbot.perception.localize import (
    box_faces,
    fit_box_centre,
    fit_circle_centre,
    plan_range,
    surface_columns,
    visible_width,
)
from sarbot.world.geometry import Shape2D, cast_rays

W, H, HFOV = 640, 480, math.radians(62.0)
F = (W / 2) / math.tan(HFOV / 2)


def box_depth(distance_m: float, yaw_rad: float, side_m: float = 0.8) -> tuple[np.ndarray, Detection, float]:
    """z-depth image of a square prism straight ahead of the camera (plan view: camera at the origin looking
    along +x), its detection box, and the true plan distance to its nearest point."""
    shape = Shape2D("obstacle", "fire", "box", distance_m, 0.0, 1.0, hx=side_m / 2, hy=side_m / 2, yaw=yaw_rad)
    u = np.arange(W) - (W - 1) / 2.0
    ang = -np.arctan2(u, F)  # image columns run to the camera's right, plan angles to its left
    r = cast_rays((0.0, 0.0), ang, [shape], 20.0)
    z = r * np.cos(ang)
    depth = np.full((H, W), np.inf, dtype=np.float32)
    rows = slice(H // 2 - 60, H // 2 + 60)
    depth[rows, :] = z[None, :]
    cols = np.flatnonzero(np.isfinite(z))
    det = Detection(
        "fire", (int(cols[0]), rows.start, int(cols[-1]) + 1, rows.stop), ((cols[0] + cols[-1]) / 2, H / 2), 0.9, 1
    )
    dense = np.linspace(ang[cols[0]], ang[cols[-1]], 4001)
    front = float(np.min(cast_rays((0.0, 0.0), dense, [shape], 20.0)))
    return depth, det, front


@settings(max_examples=25, deadline=None)
@given(st.floats(1.5, 4.0), st.floats(0.0, math.pi / 2))
def test_plan_range_finds_the_front_at_any_yaw(distance_m: float, yaw_rad: float) -> None:
    depth, det, front = box_depth(distance_m, yaw_rad)
    mask = np.isfinite(depth)
    assert plan_range(depth, mask, det, HFOV) == pytest.approx(front, abs=0.01)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.5, 4.0), st.floats(0.0, math.pi / 2))
def test_front_plus_half_the_visible_width_is_the_centre_at_any_yaw(distance_m: float, yaw_rad: float) -> None:
    """Warehouse seed 8: corner-on views took the box's pixel width at the corner's range, and the fire came out
    12 cm short of its centre at 2.5 m. The worst over yaw (1-degree grid): 7.2 cm at 1.5 m, 5.4 cm at 2 m,
    3.3 cm at 3 m, 2.3 cm at 4 m, never worse than the old way (21 / 16 / 11 / 8 cm). The rule is exact face-on
    and corner-on; near face-on the perspective view hides the side face that it counts."""
    depth, det, front = box_depth(distance_m, yaw_rad)
    width = visible_width(depth, np.isfinite(depth), det, HFOV)
    assert width is not None
    assert front + width / 2 == pytest.approx(distance_m, abs=0.08)
    old = (det.box_px[2] - det.box_px[0]) * front / F
    assert abs(front + width / 2 - distance_m) <= abs(front + old / 2 - distance_m) + 0.005


def test_corner_on_the_visible_width_is_the_diagonal() -> None:
    depth, det, front = box_depth(2.5, math.pi / 4)
    width = visible_width(depth, np.isfinite(depth), det, HFOV)
    assert width == pytest.approx(0.8 * math.sqrt(2), abs=0.01)
    old = (det.box_px[2] - det.box_px[0]) * front / F  # the box's pixel width at the front's range
    assert 0.8 * math.sqrt(2) - old > 0.2


def test_corner_on_front_is_not_a_percentile_behind_it() -> None:
    """Corner-on, the depth profile is a V: the 10th percentile of all pixels lies ~6 cm behind the corner."""
    depth, det, front = box_depth(3.0, math.pi / 4)
    mask = np.isfinite(depth)
    z = depth[mask]
    assert np.percentile(z, 10) - front > 0.04  # what the old estimator did
    assert abs(plan_range(depth, mask, det, HFOV) - front) < 0.01


def test_stray_pixels_and_empty_masks() -> None:
    depth, det, front = box_depth(2.5, 0.3)
    mask = np.isfinite(depth)
    noisy = depth.copy()
    noisy[det.box_px[1] + 5, det.box_px[0] + 40] = 0.3  # one stray near pixel (dust, a glint)
    assert plan_range(noisy, mask, det, HFOV) == pytest.approx(front, abs=0.01)
    assert plan_range(depth, np.zeros_like(mask), det, HFOV) is None


@settings(max_examples=50, deadline=None)
@given(
    st.floats(-5, 5),
    st.floats(-5, 5),
    st.floats(0.1, 0.6),
    st.floats(-math.pi, math.pi),
    st.floats(math.radians(20), math.radians(80)),
)
def test_circle_of_known_radius_from_a_partial_arc(cx: float, cy: float, r: float, facing: float, half: float) -> None:
    """Any visible arc of 40 degrees or more fixes the centre, from an initial guess up to r/2 off, with points
    from the background mixed in."""
    rng = np.random.default_rng(0)
    a = facing + np.linspace(-half, half, 60)
    pts = np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1) + rng.normal(0, 0.001, (60, 2))
    pts = np.vstack([pts, [[cx + 3 * math.cos(facing), cy + 3 * math.sin(facing)]]])  # a background column
    init = np.array([cx, cy]) + 0.5 * r * np.array([math.cos(facing + 1.0), math.sin(facing + 1.0)])
    c = fit_circle_centre(pts, r, init)
    assert c is not None
    assert math.hypot(c[0] - cx, c[1] - cy) < 0.005


def test_circle_fit_needs_points() -> None:
    assert fit_circle_centre(np.zeros((3, 2)), 0.3, np.zeros(2)) is None


def test_surface_columns_of_a_cylinder_lie_on_it() -> None:
    """Plan-view surface points of a cylinder straight ahead lie on its rim (camera at the origin, +z ahead)."""
    d, r = 2.0, 0.3
    shape = Shape2D("victim", "v", "circle", d, 0.0, 1.0, radius=r)
    u = np.arange(W) - (W - 1) / 2.0
    ang = -np.arctan2(u, F)
    z = cast_rays((0.0, 0.0), ang, [shape], 20.0) * np.cos(ang)
    depth = np.full((H, W), np.inf, dtype=np.float32)
    depth[200:300, :] = z[None, :]
    cols = np.flatnonzero(np.isfinite(z))
    det = Detection("victim", (int(cols[0]), 200, int(cols[-1]) + 1, 300), (float(cols.mean()), 250.0), 1.0, 1)
    pts = surface_columns(depth, np.isfinite(depth), det, HFOV)
    assert len(pts) == len(cols)
    # optical (x right, z ahead) -> plan (ahead, left): the rim is at distance r from (d, 0)
    assert np.allclose(np.hypot(pts[:, 1] - d, -pts[:, 0]), r, atol=2e-3)


def test_a_range_from_behind_a_round_object_is_told_by_its_width() -> None:
    from sarbot.perception.localize import beam_passed_round_object

    w, hfov = 640, math.radians(62.0)
    f = (w / 2) / math.tan(hfov / 2)
    # a 0.3 m victim straight ahead, its front 1.5 m away: it spans 2 asin(0.3 / 1.8) = 19.2 degrees
    half = f * math.tan(math.asin(0.3 / 1.8))
    x0, x1 = w / 2 - half, w / 2 + half
    assert not beam_passed_round_object(x0, x1, w, hfov, 1.5, 0.3)
    assert not beam_passed_round_object(x0, x1, w, hfov, 2.0, 0.3)  # a range a little long still passes
    assert beam_passed_round_object(x0, x1, w, hfov, 3.0, 0.3)  # the wall behind it
    # cut by the image border (half of it seen): narrower, never taken for a missed beam
    assert not beam_passed_round_object(w / 2, x1, w, hfov, 1.5, 0.3)


def test_an_edge_bordered_by_a_nearer_surface_is_an_occluders() -> None:
    from sarbot.perception.localize import occluded_edge

    def scene(right_m: float, floor: bool = True) -> np.ndarray:
        z = np.full((480, 640), 6.0, dtype=np.float32)  # the far wall
        if floor:
            z[260:, :] = np.linspace(3.0, 0.5, 220, dtype=np.float32)[:, None]  # the floor, nearer downwards
        z[60:300, 250:400] = 3.0  # the object, its front at 3 m
        z[40:300, 400:500] = right_m  # what stands to its right
        return z

    det = Detection("fire", (250, 60, 400, 300), (325.0, 180.0), 0.9, 36000.0)
    assert occluded_edge(scene(2.0), None, det)  # a pillar 1 m in front hides its right part
    assert not occluded_edge(scene(6.0), None, det)  # background behind: its own edge
    assert not occluded_edge(scene(3.1), None, det)  # a neighbour beside it, not in front
    assert not occluded_edge(scene(np.inf), None, det)  # nothing (no return)
    # the floor in front of the object, below the image's middle, never counts
    floor_only = Detection("fire", (250, 60, 400, 470), (325.0, 260.0), 0.9, 36000.0)
    assert not occluded_edge(scene(6.0), None, floor_only)
    # an object entirely below the middle rows: no rows to test, no verdict
    low = Detection("victim", (250, 300, 400, 470), (325.0, 380.0), 0.9, 20000.0)
    assert not occluded_edge(scene(2.0), None, low)


def test_rim_pixels_with_an_occluders_depth_are_dropped() -> None:
    """An 8-pixel sliver of a victim 5.4 m away beside a box corner 3.6 m away, whose first column the colour image
    blends into the corner (as in warehouse seed 8): that column goes, and the front's percentile is the victim's.
    An object's own rim behind its front (a cylinder's sides) stays."""
    from sarbot.perception.localize import depth_range
    from sarbot.perception.node import drop_occluder_rim

    depth = np.full((40, 40), 8.5, dtype=np.float32)
    depth[:, :10] = 3.6  # the corner
    depth[5:35, 10:17] = 5.4  # the sliver
    mask = np.zeros((40, 40), dtype=bool)
    mask[5:35, 9:17] = True  # column 9: blended, the corner's depth
    det = Detection("victim", (9, 5, 17, 35), (13.0, 20.0), 1.0, int(mask.sum()))
    assert depth_range(depth, mask, det, 10.0) == pytest.approx(3.6)
    kept = drop_occluder_rim(mask, depth, det.box_px)
    assert not kept[:, 9].any() and kept[5:35, 10:17].all()
    assert depth_range(depth, kept, det, 10.0) == pytest.approx(5.4)
    # a cylinder's sides lie behind its front: nothing is dropped
    cyl = np.full((40, 40), 8.5, dtype=np.float32)
    cyl[5:35, 10:30] = 2.0 + 0.3 * (1 - np.cos(np.linspace(-1.2, 1.2, 20)))[None, :]
    m2 = np.zeros((40, 40), dtype=bool)
    m2[5:35, 10:30] = True
    assert np.array_equal(drop_occluder_rim(m2, cyl, (10, 5, 30, 35)), m2)


def plan_points(cols: np.ndarray) -> np.ndarray:
    """Optical (x right, z forward) plan points as the plan view of box_depth (x forward, y left)."""
    return np.stack([cols[:, 1], -cols[:, 0]], axis=1)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.5, 4.0), st.floats(0.0, math.pi / 2), st.floats(0.4, 1.0))
@example(3.0, 1.5, 0.4375)  # the side one column short: 1.16 cm before the half-spacing at the face's free end
def test_square_fitted_to_the_visible_faces_is_centred_at_any_yaw(distance_m: float, yaw: float, side: float) -> None:
    """The fit is exact where front plus half the visible width is not (up to 7 cm at 1.5 m, near face-on):
    within 1.1 cm at any yaw and size (the worst of 1500 random draws: 0.99 cm, small squares near face-on, where
    the second face is a pixel's sliver), its side within 2 cm."""
    depth, det, _ = box_depth(distance_m, yaw, side)
    cols = surface_columns(depth, np.isfinite(depth), det, HFOV)
    fit = fit_box_centre(plan_points(cols), np.zeros(2))
    assert fit is not None
    centre, sides, _ = fit
    assert math.hypot(centre[0] - distance_m, centre[1]) <= 0.011
    assert sides == pytest.approx([side, side], abs=0.02)


def test_box_fit_side_is_unbiased() -> None:
    """A face's span between its outermost columns is a column's footprint short of the face: over yaws every
    degree at 2 and 4 m the fitted side is right on average (within 1 mm; 2.8 mm short without the half spacing
    at the free ends) and never more than 8 mm off."""
    errors = []
    for distance_m in (2.0, 4.0):
        for yaw_deg in range(90):
            depth, det, _ = box_depth(distance_m, math.radians(yaw_deg), 0.6)
            fit = fit_box_centre(plan_points(surface_columns(depth, np.isfinite(depth), det, HFOV)), np.zeros(2))
            assert fit is not None
            errors.append(fit[1][0] - 0.6)
    assert abs(float(np.mean(errors))) <= 0.001
    assert float(np.max(np.abs(errors))) <= 0.008


def test_box_fit_yaw_and_face_on_centre() -> None:
    """Points on two faces of a 0.8 m square turned 30 degrees give its yaw; one face seen square on (the
    viewer's projection inside the span) puts the centre on the face's middle, half a side behind it."""
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    t = (np.arange(50) + 0.5) / 50 * 0.8 - 0.4  # as image columns sample a face: at their footprints' centres
    south = np.stack([t * c + 0.4 * s, t * s - 0.4 * c], axis=1)  # the faces at -0.4 along each axis
    west = np.stack([-0.4 * c - t * s, -0.4 * s + t * c], axis=1)
    fit = fit_box_centre(np.concatenate([south, west]) + np.array([5.0, 3.0]), np.array([2.0, 0.0]))
    assert fit is not None
    assert fit[0] == pytest.approx([5.0, 3.0], abs=0.005)
    assert math.degrees(fit[2]) % 90 == pytest.approx(30.0, abs=0.2)
    face = np.stack([np.full(50, 4.6), 2.6 + (np.arange(50) + 0.5) / 50 * 0.8], axis=1)
    fit = fit_box_centre(face, np.array([1.0, 3.1]))
    assert fit is not None
    assert fit[0] == pytest.approx([5.0, 3.0], abs=0.005)
    assert fit_box_centre(face[:4], np.array([1.0, 3.1])) is None


def test_box_faces_reach_past_the_colour_mask_and_stop_at_the_background() -> None:
    """The colour rule catches the face's middle third only, and a wall stands a metre behind: the faces from
    depth span the whole face and no wall; with a mask that has no depth at all, the same."""
    depth, det, _ = box_depth(2.5, 0.0)
    wall = np.isinf(depth) & (np.arange(H)[:, None] >= H // 2 - 60) & (np.arange(H)[:, None] < H // 2 + 60)
    x0, y0, x1, y1 = det.box_px
    depth[wall] = 3.9  # a wall behind the fire, in the box's rows
    det = type(det)(det.kind, (x0 - 20, y0, x1 + 20, y1), det.centroid_px, det.score, det.area_px)  # a loose box
    mask = np.zeros(depth.shape, dtype=bool)
    third = (x1 - x0) // 3
    mask[y0:y1, x0 + third : x1 - third] = True
    whole = surface_columns(depth, np.isfinite(depth) & (depth < 3.0), det, HFOV)
    for colour in (surface_columns(depth, mask, det, HFOV), np.zeros((0, 2))):
        faces = box_faces(depth, colour, det, HFOV)
        assert len(faces) == len(whole)
        assert faces[:, 1].max() < 3.0
        fit = fit_box_centre(plan_points(faces), np.zeros(2))
        assert fit is not None and math.hypot(fit[0][0] - 2.5, fit[0][1]) <= 0.01


def test_surface_columns_match_a_per_column_median() -> None:
    """Oracle: the vectorised column medians equal np.median over each column's object pixels, to the bit."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        depth = rng.uniform(1.0, 5.0, (120, 200)).astype(np.float32)
        depth[rng.random(depth.shape) < 0.1] = np.inf
        mask = rng.random(depth.shape) < rng.uniform(0.02, 0.9)
        det = Detection("fire", (10, 5, 180, 100), (95.0, 50.0), 0.9, 1)
        got = surface_columns(depth, mask, det, HFOV)
        z = depth[5:100, 10:180].astype(np.float64)
        ok = np.isfinite(z) & mask[5:100, 10:180]
        cols = np.flatnonzero(ok.sum(axis=0) >= 3)
        assert np.array_equal(got[:, 1], [np.median(z[ok[:, c], c]) for c in cols])
