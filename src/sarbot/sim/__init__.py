"""The MuJoCo simulator backend: builds a world and a TurtleBot3 Waffle from a scenario, steps the physics and
produces LiDAR, wheel odometry and RGB-D camera data through the :class:`sarbot.core.robot.Robot` protocol."""

import os

# MuJoCo picks its OpenGL backend when first imported: offscreen EGL unless the user chose another.
os.environ.setdefault("MUJOCO_GL", "egl")
