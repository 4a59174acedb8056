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
"""

from __future__ import annotations

import ctypes.util
import os
import sys
import time
from typing import Sequence

from mjx_explorer.study import entry
from mjx_explorer.world import catalog


def choose_gl(requested: str | None) -> None:
  """Sets MUJOCO_GL (and PYOPENGL_PLATFORM) before mujoco is imported."""
  gl = requested or os.environ.get("MUJOCO_GL")
  if not gl:
    gl = "osmesa" if ctypes.util.find_library("OSMesa") and not os.environ.get("DISPLAY") else "egl"
  os.environ["MUJOCO_GL"] = gl
  if gl in ("egl", "osmesa"):
    os.environ.setdefault("PYOPENGL_PLATFORM", gl)


def build_parser(prog: str = "make_video.py") -> entry.Parser:
  """The flags of ``scripts/make_video.py``."""
  ap = entry.parser(prog, __doc__)
  ap.add_argument("--maze", default="maze1")
  ap.add_argument("--profile", default="self-tuning", help="high, low or self-tuning")
  ap.add_argument("--robot", default="panda", choices=["panda", "peg"])
  ap.add_argument("--out", default="docs/maze1_self_tuning.gif",
                  help=".gif or .mp4 (MP4 needs the ffmpeg program)")
  ap.add_argument("--width", type=int, default=320)
  ap.add_argument("--height", type=int, default=240)
  ap.add_argument("--fps", type=float, default=12.0, help="frames per second of video")
  ap.add_argument("--speed", type=float, default=3.0,
                  help="simulated seconds per second of video")
  ap.add_argument("--duration", type=float, default=None, help="time limit, s")
  ap.add_argument("--lateral", type=float, default=0.0, help="start offset, m")
  ap.add_argument("--heading", type=float, default=0.0, help="start heading offset, deg")
  ap.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
  ap.add_argument("--azimuth", type=float, default=180.0)
  ap.add_argument("--elevation", type=float, default=-60.0)
  ap.add_argument("--gl", choices=["egl", "osmesa", "glfw"], help="OpenGL backend (MUJOCO_GL)")
  ap.add_argument("--strict", action="store_true", help="exit 1 when no OpenGL is available")
  ap.set_defaults(func=cmd_video)
  return ap


def cmd_video(args) -> int:
  """Replays the instance and writes its video (module docstring)."""
  choose_gl(args.gl)
  # after choose_gl: mujoco reads MUJOCO_GL when it is first imported
  from mjx_explorer import params as params_lib
  from mjx_explorer.loop import rollout as rollout_lib
  from mjx_explorer.study import instances as instances_lib
  from mjx_explorer.viz import render

  inst = instances_lib.Instance(args.maze, args.lateral, args.heading, seed=args.seed)
  p = params_lib.make(args.profile)
  geometry = catalog.geometry(args.maze)
  ok, why = render.available()
  if not ok:
    print(f"make_video: skipped: {why}", file=sys.stderr)
    return 1 if args.strict else 0
  duration = args.duration or instances_lib.time_limit(geometry.length, float(p.v_explore))
  cfg = rollout_lib.RolloutConfig(scene=instances_lib.scene_for([inst], robot=args.robot),
                                  duration=duration)
  every = max(int(round(args.speed / args.fps / cfg.dt)), 1)
  t0 = time.perf_counter()
  print(f"make_video: replaying {args.maze}, {args.robot}, {args.profile} (limit {duration:g} s, "
        f"a frame every {every} control steps) ...", file=sys.stderr)
  rec = render.record(cfg, inst, p, every=every)
  m = rec.metrics
  outcome = ("success", "error", "timeout")[int(m["outcome"][0])]
  print(f"make_video: {outcome}, CT {float(m['ct'][0]):.1f} s, F_avg {float(m['f_avg'][0]):.1f} N, "
        f"dx_max {float(m['dx_max'][0]):.3f} m; {len(rec)} frames "
        f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
  cam = render.maze_camera(rec.world, rec.scene, azimuth=args.azimuth, elevation=args.elevation)
  images = render.frames(rec, args.width, args.height, camera=cam, label=args.profile)
  out = render.write_video(images, args.out, fps=args.fps)
  size = out.stat().st_size / 1e6
  print(f"make_video: wrote {out} ({len(images)} frames, {len(images) / args.fps:.1f} s at "
        f"{args.fps:g} fps, {size:.1f} MB; {time.perf_counter() - t0:.0f} s)", file=sys.stderr)
  return 0


def main(argv: Sequence[str] | None = None, prog: str = "make_video.py") -> int:
  return entry.main(build_parser(prog), argv)
