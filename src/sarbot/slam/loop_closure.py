"""Loop closure for :class:`~sarbot.slam.node.SlamNode`: find an older keyframe near the new one, match the new
scan against the map those keyframes made, and accept the match only when it survives every check:

1. the match is good and unambiguous (score, a rival pose scoring nearly as well: a look-alike place);
2. it fixes position, not heading alone (a bare wall's closure constrains only one direction);
3. it is consistent with the drift the chain between the two keyframes can have built up (a chi-square gate on
   the relative pose, Olson 2009 "Recognizing places using spectrally clustered local matches" uses the same
   idea of checking a hypothesis against the odometry chain); the chain is the graph's shortest one between
   them, through the loops closed so far, not the robot's whole path;
4. a large correction must be confirmed by the next attempt, and one beyond the drift gate by the next two, seen
   from another view of the old place: confirming attempts must form, with the graph's chains between them, a
   loop that closes (pairwise consistency of hypotheses, as in Olson's group test), so a drift larger than
   modelled (real odometry) is still corrected while a look-alike place, which gives corrections that do not
   agree, is not, and matches against one spot (the keyframes a robot made turning there), which repeat one
   error, do not confirm each other.

Every attempt is logged (:class:`ClosureAttempt`), accepted or not, with the reason: ``closures.csv``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from sarbot.core.transforms import Pose2D
from sarbot.slam.matcher import likelihood_field, match

if TYPE_CHECKING:
    from sarbot.slam.node import SlamNode

FloatArray = npt.NDArray[np.float64]
Hypothesis = tuple[int, int, Pose2D, FloatArray, bool]  # old keyframe, new keyframe, measured, covariance, in gate


@dataclass(frozen=True, slots=True)
class ClosureAttempt:
    """One loop-closure attempt: the new keyframe, the old one it was matched to, what the match gave and what
    became of it (``accepted``, ``pending`` confirmation, or ``rejected`` with ``reason``)."""

    keyframe: int
    candidate: int
    stamp_s: float
    distance_m: float  # between the two keyframes' estimates before the closure
    score: float
    ambiguity: float
    sigma_xy_m: float
    chi2: float
    correction_m: float
    correction_deg: float
    outcome: str
    reason: str
    measured: Pose2D | None = None  # the new keyframe in the old one's frame, as the match gave it (None: no match)

    FIELDS = (
        "keyframe",
        "candidate",
        "stamp_s",
        "distance_m",
        "score",
        "ambiguity",
        "sigma_xy_m",
        "chi2",
        "correction_m",
        "correction_deg",
        "outcome",
        "reason",
    )

    def row(self) -> list[str]:
        out = []
        for name in self.FIELDS:
            v = getattr(self, name)
            out.append(f"{v:.4f}" if isinstance(v, float) and math.isfinite(v) else ("" if v is None else str(v)))
        return out


class LoopCloser:
    """The loop-closure step of a :class:`SlamNode` (reads its keyframes and graph, adds loop edges)."""

    def __init__(self, node: SlamNode) -> None:
        self.node = node
        self._travel = np.zeros(0)  # the keyframes' path lengths, as far as read (keyframes are only appended)
        self.attempts: list[ClosureAttempt] = []
        self.rejected = 0
        self.unconfirmed = 0
        self._since_try = 0
        self._pending: list[Hypothesis] = []

    def _log(
        self,
        k: int,
        i: int,
        d: float,
        outcome: str,
        reason: str = "",
        measured: Pose2D | None = None,
        **fields: float,
    ) -> None:
        base = dict.fromkeys(("score", "ambiguity", "sigma_xy_m", "chi2", "correction_m", "correction_deg"), math.nan)
        base.update(fields)
        self.attempts.append(
            ClosureAttempt(
                k, i, self.node.keyframes[k].stamp_s, d, outcome=outcome, reason=reason, measured=measured, **base
            )
        )

    def _drift_sd(self, travel_m: float) -> tuple[float, float]:
        """SD (m, rad) of the drift a chain of that length can have built up (``loop_drift_*`` + 5 cm, 0.02 rad)."""
        cfg = self.node.config
        return cfg.loop_drift_frac * travel_m + 0.05, cfg.loop_drift_rad_per_m * travel_m + 0.02

    def _candidate(self, k: int, pose: Pose2D) -> tuple[int, float]:
        """The old keyframe nearest the estimate in units of its search radius: ``loop_search_radius_m``, or
        three drift SDs of the path back to it where that is larger (a long loop may have drifted farther)."""
        cfg, keyframes = self.node.config, self.node.keyframes
        travelled = self._travelled(k)
        gap = keyframes[k].travelled_m - travelled
        n = int(np.count_nonzero(gap >= cfg.loop_min_travel_m))  # keyframes are in travel order
        if n == 0:
            return -1, math.inf
        xy = self.node.graph.xyt()[:n, :2]
        d = np.hypot(xy[:, 0] - pose.x, xy[:, 1] - pose.y)
        q = d / np.maximum(cfg.loop_search_radius_m, 3.0 * (cfg.loop_drift_frac * gap[:n] + 0.05))
        best = int(np.argmin(q))
        return (best, float(d[best])) if q[best] <= 1.0 else (-1, math.inf)

    def _travelled(self, n: int) -> FloatArray:
        """The path length (m) to each of the first ``n`` keyframes."""
        have = len(self._travel)
        if n > have:
            more = self.node.keyframes[have:n]
            self._travel = np.concatenate(
                [self._travel, np.fromiter((kf.travelled_m for kf in more), dtype=np.float64, count=len(more))]
            )
        return self._travel[:n]

    def _chain_m(self, i: int, k: int) -> float:
        """The path length (m) of the shortest chain of the graph between keyframes i and k: along the keyframes,
        or through the loops closed so far, each of which ties its two ends together. What the relative pose of i
        and k can have drifted grows with this chain, not with the robot's path between them: a robot that closed
        a loop to a place a minute ago is not 80 m of drift away from it, whatever its path since."""
        node = self.node
        travelled = self._travelled(k + 1)
        loops = [(i, j) for i, j in node.graph.loops if i <= k and j <= k]
        direct = float(travelled[k] - travelled[i])
        if not loops:
            return direct
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        a = np.sort(np.array(loops, dtype=np.int64), axis=1)
        rows = np.concatenate([np.arange(k), a[:, 0]])
        cols = np.concatenate([np.arange(1, k + 1), a[:, 1]])
        # a loop edge's length: a millimetre (zero-weight entries would vanish from the sparse matrix)
        weights = np.concatenate([np.maximum(np.diff(travelled), 1e-6), np.full(len(a), 1e-3)])
        # one entry per pair of keyframes, the shortest (a sparse matrix would add up duplicates)
        order = np.lexsort((weights, cols, rows))
        rows, cols, weights = rows[order], cols[order], weights[order]
        first = np.ones(len(rows), dtype=bool)
        first[1:] = (np.diff(rows) != 0) | (np.diff(cols) != 0)
        graph = coo_matrix((weights[first], (rows[first], cols[first])), shape=(k + 1, k + 1)).tocsr()
        dist = dijkstra(graph, directed=False, indices=k, limit=direct + 1e-9)
        return float(min(direct, dist[i]))

    def try_close(self, k: int, pose: Pose2D) -> bool:
        """Try to close a loop from keyframe ``k`` at ``pose``; True when loop edges were added."""
        node, cfg = self.node, self.node.config
        self._since_try += 1
        if self._since_try < cfg.loop_every_keyframes:
            return False
        kf = node.keyframes[k]
        if len(kf.points_base) < max(cfg.min_match_points, cfg.loop_min_points):
            return False
        best, best_d = self._candidate(k, pose)
        if best < 0:
            return False
        self._since_try = 0
        lo, hi = max(0, best - cfg.loop_neighbours), min(k, best + cfg.loop_neighbours + 1)
        # only neighbours that are themselves old enough: the local map must not contain the current chain
        idx = [i for i in range(lo, hi) if kf.travelled_m - node.keyframes[i].travelled_m >= cfg.loop_min_travel_m]
        ref = node.reference_points(idx)
        if len(ref) < cfg.min_match_points:
            return False
        # the search window: the configured one, or three drift SDs of the loop where larger (capped); a wide
        # window runs its coarse pass on coarser cells, so that its cost stays near that of the configured one
        sxy, sth = self._drift_sd(kf.travelled_m - node.keyframes[best].travelled_m)
        win_xy = max(cfg.loop_window_xy_m, min(3.0 * sxy, cfg.loop_window_max_xy_m))
        win_th = max(cfg.loop_window_theta_rad, min(3.0 * sth, cfg.loop_window_max_theta_rad))
        coarse = max(4, math.ceil(4 * win_xy / cfg.loop_window_xy_m))
        half = cfg.match_range_m + win_xy + 0.5
        field = likelihood_field(ref, (pose.x, pose.y), half, cfg.resolution_m, cfg.field_sigma_m)
        result = match(
            field,
            kf.points_base,
            pose,
            win_xy,
            win_th,
            coarse_factor=coarse,
            candidates=8 if coarse == 4 else 16,
            point_sigma_m=cfg.point_sigma_m,
            point_correlation=cfg.point_correlation,
        )
        corr = (
            result.pose.x - pose.x,
            result.pose.y - pose.y,
            math.remainder(result.pose.theta - pose.theta, 2 * math.pi),
        )
        sigma_xy = math.sqrt(float(np.max(np.linalg.eigvalsh(result.covariance[:2, :2]))))
        info = {
            "score": result.score,
            "ambiguity": result.ambiguity,
            "sigma_xy_m": sigma_xy,
            "correction_m": math.hypot(corr[0], corr[1]),
            "correction_deg": math.degrees(corr[2]),
        }
        anchor = node.graph.pose(best)
        measured = anchor.between(result.pose)
        log: Callable[..., None] = lambda outcome, reason="", **more: self._log(  # noqa: E731
            k, best, best_d, outcome, reason, measured, **info, **more
        )
        # a sensor and building whose good local matches score lower (long-range, cluttered, sparse scans) are
        # held to 80 % of their own median local score; a closure is informative while its position SD stays
        # below a fifth of the drift it corrects
        min_score = min(cfg.loop_min_score, 0.8 * node.median_match_score)
        max_sigma = max(cfg.loop_max_sigma_xy_m, 0.2 * sxy)
        if result.score < min_score:
            log("rejected", "score")
            return False
        if result.ambiguity > cfg.loop_max_ambiguity:
            log("rejected", "ambiguous")
            return False
        if sigma_xy > max_sigma:
            # the scan constrains heading but not position (a look-alike stretch of wall): its position would
            # be the match's guess, and a later confirmation could agree with the same guess
            self.rejected += 1
            log("rejected", "position not fixed")
            return False
        cov = node.match_covariance(result.covariance, anchor.theta)
        chi2 = self._chi2(best, k, measured, cov)
        within = chi2 <= cfg.loop_chi2_gate
        small = math.hypot(corr[0], corr[1]) <= cfg.loop_direct_xy_m and abs(corr[2]) <= cfg.loop_direct_theta_rad
        if within and (cfg.loop_confirmations <= 1 or small):
            node.graph.add_edge("loop", best, k, measured, cov)  # a small correction: the drift this SLAM has
            log("accepted", chi2=chi2)
            return True
        if not within and cfg.loop_confirmations <= 1:
            self.rejected += 1
            log("rejected", "beyond the drift", chi2=chi2)
            return False
        # a large correction, or one beyond the drift the chain should have: it needs attempts that agree with
        # it (each a loop i1 -> k1 -> k2 -> i2 -> i1 that closes): one more within the drift, two beyond it
        hyp = (best, k, measured, cov, within)
        horizon = 3 * cfg.loop_every_keyframes + 3
        recent = [h for h in self._pending if k - h[1] <= 2 * horizon]
        # the group it joins: earlier attempts that agree with it, and those that agree with them (a chain of
        # agreeing neighbours: each pair of successive attempts closes its loop)
        group: set[int] = set()
        frontier = [hyp]
        while frontier:
            h0 = frontier.pop()
            for n, h in enumerate(recent):
                if n not in group and self._agree(h, h0):
                    group.add(n)
                    frontier.append(h)
        agreeing = [recent[n] for n in sorted(group)]
        needed = max(1, cfg.loop_confirmations - 1) if within else max(2, cfg.loop_confirmations)
        self._pending = [*recent, hyp]
        if len(agreeing) < needed:
            if recent and not agreeing:
                self.unconfirmed += 1
                log("pending", "disagrees with the previous attempts", chi2=chi2)
            else:
                log("pending", "awaits confirmation" + ("" if within else " (beyond the drift)"), chi2=chi2)
            return False
        if not within and cfg.loop_confirm_other_views and self._views([h[0] for h in agreeing] + [best]) < 2:
            # matches against one viewpoint of the old place (keyframes a robot made turning on the spot) repeat
            # one match's error, a look-alike's too: a correction beyond the drift must be confirmed from another
            # view. Another, not one per attempt: a robot back at the start of a long loop meets the spot it
            # turned on first, and the old keyframe nearest its drifted estimate repeats (ACES: three true matches
            # against two views, a 2.8 m correction left out)
            log("pending", "awaits confirmation from another view of the old place", chi2=chi2)
            return False
        for h in agreeing[-needed:]:
            node.graph.add_edge("loop", h[0], h[1], h[2], h[3])
        node.graph.add_edge("loop", best, k, measured, cov)
        self._pending = []
        log("accepted", f"confirmed by {needed} earlier attempt" + ("s" if needed > 1 else ""), chi2=chi2)
        return True

    def _views(self, candidates: list[int]) -> int:
        """How many distinct viewpoints the old keyframes give: along their path, keyframes less than a keyframe
        spacing (``keyframe_distance_m``) from the last one counted are the same view."""
        cfg, keyframes = self.node.config, self.node.keyframes
        views, last = 0, -math.inf
        for t in sorted(keyframes[i].travelled_m for i in candidates):
            if t >= last + cfg.keyframe_distance_m - 1e-9:
                views, last = views + 1, t
        return views

    def _agree(self, a: Hypothesis, b: Hypothesis) -> bool:
        """Two closures agree when the loop they form with the graph's chains closes: z_a, then the chain
        k_a -> k_b, then z_b back, then the chain i_b -> i_a, is the identity (Olson's pairwise consistency),
        within ``loop_confirm_*`` plus what the two short chains can drift (1 cm and 0.1 degree per metre)."""
        node, cfg = self.node, self.node.config
        (ia, ka, za, _, _), (ib, kb, zb, _, _) = a, b
        g = node.graph
        loop = za.compose(g.pose(ka).between(g.pose(kb))).compose(zb.inverse()).compose(g.pose(ib).between(g.pose(ia)))
        kf = node.keyframes
        travel = abs(kf[kb].travelled_m - kf[ka].travelled_m) + abs(kf[ib].travelled_m - kf[ia].travelled_m)
        return (
            math.hypot(loop.x, loop.y) <= cfg.loop_confirm_xy_m + 0.01 * travel
            and abs(math.remainder(loop.theta, 2 * math.pi)) <= cfg.loop_confirm_theta_rad + 0.00175 * travel
        )

    def _chi2(self, i: int, k: int, measured: Pose2D, cov: FloatArray) -> float:
        """Chi-square of the closure against the drift the chain between i and k can have built up: the relative
        pose's uncertainty grows with the path length between them (``loop_drift_frac`` of it + 5 cm,
        ``loop_drift_rad_per_m`` + 0.02 rad); a match of a look-alike place that would move the robot farther is
        rejected."""
        node = self.node
        pi, pk = node.graph.pose(i), node.graph.pose(k)
        predicted = pi.between(pk)
        nu = np.array(
            [
                measured.x - predicted.x,
                measured.y - predicted.y,
                math.remainder(measured.theta - predicted.theta, 2 * math.pi),
            ]
        )
        chain_m = self._chain_m(i, k) if node.config.loop_drift_over_graph else None
        sxy, sth = self._drift_sd(
            chain_m if chain_m is not None else node.keyframes[k].travelled_m - node.keyframes[i].travelled_m
        )
        return float(nu @ np.linalg.solve(np.diag([sxy**2, sxy**2, sth**2]) + cov, nu))
