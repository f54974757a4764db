"""touchteleop: a browser console for touch teleoperation of a force-controlled Panda."""

import os

# MuJoCo reads MUJOCO_GL at its first import; every entry point imports this package first.
os.environ.setdefault("MUJOCO_GL", "egl")
