"""Settings for everything pytest collects: the unit tests and the book's notebooks (nbmake)."""

import os

os.environ.setdefault("ERL_LITE_SCALE", "smoke")  # the notebooks run at the smoke scale in tests
os.environ.setdefault("MUJOCO_GL", "egl")  # off-screen rendering of the robots
