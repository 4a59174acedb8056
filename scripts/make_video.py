#!/usr/bin/env python3
"""Renders one explorer's run as a GIF or MP4 with MuJoCo's offscreen renderer.

  MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa python scripts/make_video.py

The entry point of ``mjx_explorer.viz.video``, whose docstring describes it in full.
"""

import sys

import mjx_explorer  # noqa: F401  (the XLA CPU flag before jax starts)
from mjx_explorer.viz import video

if __name__ == "__main__":
  sys.exit(video.main(sys.argv[1:], prog="scripts/make_video.py"))
