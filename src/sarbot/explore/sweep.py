"""``sweep`` (sarbot): sweep the open space first, then tour what is left.

Two of sarbot's strategies, one after the other. While some frontier cell still has at least
``sweep_until_m2`` of unknown area in range, not counting the space behind the walls seen so far
(``gain`` with ``behind_walls_weight`` 0), the goal is ``gain``'s: the cell with the most such area per metre,
which sweeps the building's open space on an inner lap (docs/exploration.md: 75 % after 27.2 m in the warehouse,
within 0.4 m of a greedy explorer that knows the map). What that leaves are strips along the walls, corners and
shadows, the kind of remainder a greedy choice collects in a second lap; from then on the goal is ``tour``'s:
the first viewpoint of the least-cost open tour over the frontier's pieces (FUEL's global tour, Zhou et al.,
RA-L 2021). The switch is made once and for good.
"""

from __future__ import annotations

from collections.abc import Mapping

from sarbot.explore.strategies import Context, FrontierTour, Goal, InformationGain, register_strategy


@register_strategy("sweep")
class SweepThenTour(FrontierTour):
    reconsiders = True
    sweep_until_m2 = 6.0  # the sweep goes on while some frontier cell has this much unknown area in range
    sweep_behind_walls_weight = 0.0  # what the space behind the walls counts during the sweep

    def __init__(self, options: Mapping[str, float | bool] | None = None) -> None:
        super().__init__(options)
        self.sweep = InformationGain({**(options or {}), "behind_walls_weight": self.sweep_behind_walls_weight})
        self.sweeping = True

    def choose(self, ctx: Context) -> Goal | None:
        if self.sweeping:
            goal = self.sweep.choose(ctx)
            if goal is not None and self.sweep.max_gain_m2 >= self.sweep_until_m2:
                return goal
            self.sweeping = False  # the open space is seen: tour the rest
        return super().choose(ctx)
