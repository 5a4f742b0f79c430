"""Local planners (controllers) behind a small registry, so that another one (pure pursuit, MPPI) can stand in
for DWA: a controller maps (pose, current twist, global path, costmap, live scan points, parameters) to a
:class:`~sarbot.nav.dwa.DwaResult` (twist, whether any safe motion exists, the chosen rollout)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from sarbot.core.transforms import Pose2D
from sarbot.nav.costmap import Costmap
from sarbot.nav.dwa import DwaParams, DwaResult, dwa_step

Controller = Callable[
    [Pose2D, float, float, npt.NDArray[np.float64], Costmap, npt.NDArray[np.float64] | None, DwaParams], DwaResult
]
_CONTROLLERS: dict[str, Controller] = {}


def register_controller(name: str) -> Callable[[Controller], Controller]:
    def deco(fn: Controller) -> Controller:
        if name in _CONTROLLERS:
            raise ValueError(f"controller {name!r} is already registered")
        _CONTROLLERS[name] = fn
        return fn

    return deco


def controller_names() -> list[str]:
    return sorted(_CONTROLLERS)


def make_controller(name: str) -> Controller:
    if name not in _CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(controller_names())}")
    return _CONTROLLERS[name]


register_controller("dwa")(dwa_step)
