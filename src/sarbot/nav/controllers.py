"""Local planners (controllers) behind a small registry, so that another one (pure pursuit, MPPI) can stand in
for DWA: a controller maps (pose, current twist, global path, costmap, live scan points, parameters) to a
:class:`~sarbot.nav.dwa.DwaResult` (twist, whether any safe motion exists, the chosen rollout)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from sarbot.core.registry import Registry
from sarbot.core.transforms import Pose2D
from sarbot.nav.costmap import Costmap
from sarbot.nav.dwa import DwaParams, DwaResult, dwa_step

Controller = Callable[
    [Pose2D, float, float, npt.NDArray[np.float64], Costmap, npt.NDArray[np.float64] | None, DwaParams], DwaResult
]
_CONTROLLERS: Registry[Controller] = Registry("controller")
register_controller = _CONTROLLERS.register
controller_names = _CONTROLLERS.names
make_controller = _CONTROLLERS.get

register_controller("dwa")(dwa_step)
