"""``SimTeam``: several simulated Waffles in one MuJoCo world, each a Robot of its own.

The robots share one model, one physics state and one clock: every control period each robot's command goes
through its drive's limits, the physics steps once for all, then each robot reads its sensors (in robot order,
each from its own seeded generator). They collide with each other; each LiDAR and camera sees the others. A
robot's :meth:`~sarbot.sim.backend.MujocoRobot.advance` is the team's to call (:meth:`SimTeam.advance`).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from sarbot.core.transforms import Pose2D
from sarbot.sim.backend import MujocoRobot, SimWorld
from sarbot.sim.camera import CameraRenderer
from sarbot.sim.config import SimConfig
from sarbot.sim.mjcf import TOPDOWN_CAMERA
from sarbot.world.scenario import Scenario


class SimTeam:
    """``starts`` (one pose per robot) in ``scenario``; ``rngs``: one seeded generator per robot."""

    def __init__(
        self,
        scenario: Scenario,
        starts: Sequence[Pose2D],
        config: SimConfig | None = None,
        rngs: Sequence[np.random.Generator] | None = None,
    ) -> None:
        if not starts:
            raise ValueError("a team needs at least one robot")
        self.config = config or SimConfig()
        rngs = list(rngs) if rngs is not None else [np.random.default_rng(k) for k in range(len(starts))]
        if len(rngs) != len(starts):
            raise ValueError(f"{len(starts)} starts, {len(rngs)} generators: one generator per robot")
        self.world = SimWorld(scenario, self.config, len(starts))
        self.robots = [MujocoRobot(scenario, self.config, rng, world=self.world, index=k) for k, rng in enumerate(rngs)]
        self._topdown: CameraRenderer | None = None
        self.reset(starts)

    @property
    def time_s(self) -> float:
        return self.world.ticks * self.world.dt_control

    def reset(self, starts: Sequence[Pose2D]) -> None:
        """Every robot at rest at its start; time, odometry and counters restart."""
        w = self.world
        mujoco.mj_resetData(w.model, w.data)
        w.ticks = 0
        for robot, pose in zip(self.robots, starts, strict=True):
            robot._set_base_pose(pose)
        mujoco.mj_forward(w.model, w.data)  # all placed before any scans: each sees the others where they stand
        for robot, pose in zip(self.robots, starts, strict=True):
            robot._start_state(pose)

    def advance(self, duration_s: float) -> None:
        """Run every robot's last command for ``duration_s`` (whole control periods)."""
        ticks = max(0, round(duration_s / self.world.dt_control))
        for _ in range(ticks):
            for robot in self.robots:
                robot._before_step()
            self.world.step()
            for robot in self.robots:
                robot._after_step()

    def render_topdown(self, size_px: int = 800) -> np.ndarray:
        """An orthographic top-down view of the whole scenario with every robot (RGB)."""
        for robot in self.robots:
            robot.close()  # one rendering context at a time (each costs some 100 MB)
        if self._topdown is None:
            w = self.world
            self._topdown = CameraRenderer(w.model, TOPDOWN_CAMERA, size_px, size_px, 1e3, show_robot=True, samples=4)
        return self._topdown.rgb(self.world.data)

    def close(self) -> None:
        for robot in self.robots:
            robot.close()
        if self._topdown is not None:
            self._topdown.close()
            self._topdown = None
