"""legged_design: RL-policy-guided optimal design of parallel elastic actuators for legged robots."""

import os

# Headless rendering (videos): MuJoCo reads MUJOCO_GL once, at import.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
