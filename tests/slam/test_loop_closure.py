"""Loop closure's gates: the chain a closure's drift is measured along, and the candidate search."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.transforms import Pose2D
from sarbot.slam.config import SlamConfig
from sarbot.slam.graph import Edge
from sarbot.slam.loop_closure import LoopCloser


def _node(travelled: list[float], loops: list[tuple[int, int]], poses: list[Pose2D] | None = None) -> SimpleNamespace:
    keyframes = [SimpleNamespace(travelled_m=t) for t in travelled]
    edges = [Edge("loop", i, j, Pose2D(0, 0, 0), np.eye(3)) for i, j in loops]
    edges.append(Edge("scan_match", 0, 1, Pose2D(0, 0, 0), np.eye(3)))  # other edges are the chain's own
    poses = poses or [Pose2D(t, 0.0, 0.0) for t in travelled]
    xyt = np.array([(p.x, p.y, p.theta) for p in poses])
    loop_pairs = [(e.i, e.j) for e in edges if e.kind == "loop"]
    graph = SimpleNamespace(edges=edges, loops=loop_pairs, poses=poses, pose=poses.__getitem__, xyt=lambda: xyt.copy())
    return SimpleNamespace(keyframes=keyframes, graph=graph, config=SlamConfig())


def test_the_chain_goes_through_the_loops_closed_so_far() -> None:
    travelled = [0.2 * n for n in range(400)]  # 80 m of path, a keyframe every 0.2 m
    closer = LoopCloser(_node(travelled, []))  # type: ignore[arg-type]
    assert math.isclose(closer._chain_m(10, 390), 76.0)  # no loop: the path between them
    # keyframe 380 closed a loop to keyframe 20 a few metres ago: 390 -> 380 -> 20 -> 10 is 2 + 2 m
    closer = LoopCloser(_node(travelled, [(20, 380)]))  # type: ignore[arg-type]
    assert math.isclose(closer._chain_m(10, 390), 4.0, abs_tol=0.01)
    assert math.isclose(closer._chain_m(300, 390), 18.0)  # the loop is no shortcut to keyframe 300
    # a loop between two keyframes of the chain shortens it by the path it skips; a loop closed after k (not yet
    # in its chain) changes nothing
    closer = LoopCloser(_node(travelled, [(200, 210), (5, 395)]))  # type: ignore[arg-type]
    assert math.isclose(closer._chain_m(10, 390), 74.0, abs_tol=0.01)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_the_chain_is_the_shortest_path_over_the_graph(seed: int) -> None:
    """Oracle: Floyd-Warshall over the keyframes, consecutive ones joined by their path, loops by ~0."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 40))
    travelled = np.cumsum(rng.uniform(0.05, 0.5, n)).tolist()
    loops = [tuple(sorted(int(v) for v in rng.choice(n, 2, replace=False))) for _ in range(int(rng.integers(0, 5)))]
    closer = LoopCloser(_node(travelled, loops))  # type: ignore[arg-type]
    d = np.full((n, n), np.inf)
    np.fill_diagonal(d, 0.0)
    for a in range(n - 1):
        d[a, a + 1] = d[a + 1, a] = travelled[a + 1] - travelled[a]
    for a, b in loops:
        d[a, b] = d[b, a] = min(d[a, b], 1e-3)
    k = n - 1
    for m in range(n):
        d = np.minimum(d, d[:, m, None] + d[None, m, :])
    for i in range(k):
        assert math.isclose(closer._chain_m(i, k), min(travelled[k] - travelled[i], d[i, k]), abs_tol=1e-6)


def test_the_candidate_is_the_nearest_old_keyframe_in_units_of_its_search_radius() -> None:
    travelled = [0.2 * n for n in range(100)]
    poses = [Pose2D(0.2 * n, 0.0, 0.0) for n in range(100)]
    poses[10] = Pose2D(5.0, 1.5, 0.0)  # 1.5 m from the robot, within the 2 m radius
    poses[40] = Pose2D(5.0, 1.0, 0.0)  # nearer, but only 12 m back: still old enough (6 m)
    closer = LoopCloser(_node(travelled, [], poses))  # type: ignore[arg-type]
    best, d = closer._candidate(99, Pose2D(5.0, 0.0, 0.0))
    assert best == 25 and math.isclose(d, 0.0, abs_tol=1e-9)  # keyframe 25 lies at (5, 0) itself
    best, d = closer._candidate(99, Pose2D(5.0, 0.9, 0.0))
    assert best == 40 and math.isclose(d, 0.1, abs_tol=1e-9)
    assert closer._candidate(99, Pose2D(50.0, 50.0, 0.0)) == (-1, math.inf)  # nothing within reach
    assert closer._candidate(31, Pose2D(0.0, 0.0, 0.0))[0] == 0  # keyframe 0 lies 6.2 m of path back
    assert closer._candidate(25, Pose2D(4.9, 0.0, 0.0)) == (-1, math.inf)  # too recent: within 6 m of path


def test_old_keyframes_less_than_a_keyframe_spacing_apart_are_one_view() -> None:
    # a robot that turned on the spot at 46.4 m of path (keyframes by angle), then drove on
    travelled = [46.35, 46.37, 46.39, 46.44, 46.51, 46.71, 46.91, 47.6]
    closer = LoopCloser(_node(travelled, []))  # type: ignore[arg-type]
    assert closer._views([2, 2, 2]) == 1  # the same keyframe three times
    assert closer._views([0, 1, 2, 3]) == 1  # turning on the spot: one viewpoint
    assert closer._views([2, 5]) == 2  # 0.32 m of path apart
    assert closer._views([0, 4, 5, 6, 7]) == 4  # 46.35, (46.51 is the same view), 46.71, 46.91, 47.6
