"""sarbot: an autonomous search-and-rescue robot stack (simulation, SLAM, navigation, exploration, perception)."""

__version__ = "0.9.0"

import os as _os

# MuJoCo picks its OpenGL back end when first imported: headless EGL unless the user chose another.
_os.environ.setdefault("MUJOCO_GL", "egl")
