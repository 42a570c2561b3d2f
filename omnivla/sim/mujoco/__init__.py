"""The MuJoCo SO-101 benchmark (``MujocoSim`` in ``env.py``).

Importing this package chooses the offscreen GL backend before MuJoCo loads (``render.py``): EGL unless
``MUJOCO_GL`` says otherwise.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
if os.environ["MUJOCO_GL"] == "egl":
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
