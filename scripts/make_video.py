#!/usr/bin/env python3
"""Renders one explorer's run as a GIF or MP4 with MuJoCo's offscreen renderer.

The default writes docs/maze1_self_tuning.gif: maze 1, the Panda, the self-tuning profile,
320x240, 12 frames per second of video, 3 s of simulated time per second (a frame every
0.25 s of simulated time). On a CPU machine (about 3 min on 2 cores):

  apt-get install -y libosmesa6
  MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa python scripts/make_video.py

On a GPU machine use MUJOCO_GL=egl. Without MUJOCO_GL the script picks osmesa when
libOSMesa is installed and there is no display, else egl. Without any working OpenGL it
prints one line saying so and exits with status 0 without writing anything (--strict: 1).

The replay is ``mjx_explorer.viz.render.record`` (the rollout's own ``control_step`` in a
jitted scan that also keeps the joint positions); each frame shows the stiffness ellipsoid
(k_max along the motion vector, k_min across it), the estimated external force (arrow) and
the desired position x_d (red dot).

The entry point of ``mjx_explorer.viz.video`` (it picks MUJOCO_GL before mujoco starts).
"""

import sys

import mjx_explorer  # noqa: F401  (the XLA CPU flag before jax starts)
from mjx_explorer.viz import video

if __name__ == "__main__":
  sys.exit(video.main(sys.argv[1:], prog="scripts/make_video.py"))
