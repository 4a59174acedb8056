"""Rendering rollouts with MuJoCo's own offscreen renderer: frames, GIF and MP4.

A ``TraceRow`` holds the tool centre point, not the joint positions, so rendering starts from
a replay that also records them: ``record`` runs one instance through the same
``rollout.advance`` as ``loop.runner.Runner`` (a batch of one, observing ``_render_row``) and
keeps ``d.qpos`` with the trace row every ``every`` control steps. ``frames`` sets
each recorded qpos on the scene's C model with the maze compiled in (``scene.c_model``),
renders it with ``mujoco.Renderer`` and adds three user geoms to ``renderer.scene``: the
stiffness ellipsoid (semi-axes proportional to k_max along u1 and k_min across it, centred on
the peg), the estimated external force as an arrow, and the desired position x_d as a red
dot. ``write_video`` writes a GIF (imageio) or an MP4 (the ``ffmpeg`` program).

OpenGL: MuJoCo picks its backend from ``MUJOCO_GL`` when ``mujoco`` is first imported, so set
it before importing anything: ``MUJOCO_GL=egl`` on a GPU machine, ``MUJOCO_GL=osmesa
PYOPENGL_PLATFORM=osmesa`` on a CPU with ``libosmesa6``. Without a working backend,
``frames`` raises ``RenderUnavailable`` (one line saying what to set) before any work.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import shutil
import subprocess
import warnings
from pathlib import Path
from typing import Any, Sequence

import jax
import mujoco
import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.planning import modes as modes_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import catalog


class RenderUnavailable(RuntimeError):
  """No OpenGL context could be created for MuJoCo's offscreen renderer."""


GL_HINT = ("set MUJOCO_GL=egl (GPU) or MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa (CPU, "
           "apt-get install libosmesa6) before Python starts")


# ----------------------------------------------------------------------------------- replay


@dataclasses.dataclass
class Recording:
  """One instance replayed: the trace (time-major, batch axis of 1, as ``Runner.run``
  returns it, so ``viz.paper``'s figures take it with index 0), qpos per row, done per row, metrics."""

  trace: Any                 # rollout.TraceRow of numpy arrays, (T, 1, ...)
  qpos: np.ndarray           # (T, nq)
  done: np.ndarray           # (T,) bool: the instance has its outcome
  metrics: dict[str, np.ndarray]
  every: int                 # control steps between rows
  scene: scene_lib.SceneConfig
  world: scene_lib.World     # numpy leaves, unbatched (for scene.c_model)
  params: params_lib.Params
  maze: str = ""             # the instance's maze spec

  def __len__(self) -> int:
    return len(self.qpos)


def _render_row(state: rollout_lib.State, row: rollout_lib.TraceRow) -> tuple:
  """What a recording keeps of one recorded step: the trace row, qpos and the done flag."""
  return row, state.d.qpos, state.acc.done


@functools.lru_cache(maxsize=4)
def _programs(cfg: rollout_lib.RolloutConfig, chunks: int):
  """(init, advance) of a batch of one: ``rollout.advance`` recording ``_render_row``."""
  m = scene_lib.put_model(cfg.scene)
  init = jax.jit(lambda worlds, keys: rollout_lib.init_batch(cfg, m, worlds, keys))
  advance = jax.jit(lambda worlds, params, state: rollout_lib.advance(
      cfg, m, worlds, params, state, chunks * cfg.trace_every, observe=_render_row))
  return init, advance


def record(cfg: rollout_lib.RolloutConfig, instance: instances_lib.Instance,
           params: params_lib.Params, every: int = 100, segment: float = 5.0,
           hold: float = 1.0) -> Recording:
  """Replays one instance with ``rollout.advance`` and records qpos every ``every`` steps.

  Runs in segments of ``segment`` s of simulated time and stops ``hold`` s after the
  instance has its outcome (or at ``cfg.duration``). ``cfg.trace_every`` is not used.
  """
  chunks = max(int(round(segment / cfg.dt)) // every, 1)
  init, advance = _programs(dataclasses.replace(cfg, trace_every=every), chunks)
  world = instances_lib.world_of(cfg.scene, instance)
  worlds = scene_lib.stack([world])
  params = params_lib.as_arrays(params)
  state = init(worlds, instances_lib.keys([instance]))
  rows, qpos, done = [], [], []
  n_rows = -(-cfg.n_steps // every)
  hold_rows = int(round(hold / (every * cfg.dt)))
  while sum(len(q) for q in qpos) < n_rows:
    result = advance(worlds, params, state)
    state, (row, q, d) = result.state, result.trace
    rows.append(jax.device_get(row))
    qpos.append(np.asarray(q)[:, 0])
    done.append(np.asarray(d)[:, 0])
    flags = np.concatenate(done)
    if flags.any() and len(flags) - int(np.argmax(flags)) > hold_rows:
      break
  trace = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=0), *rows)
  done = np.concatenate(done)
  end = len(done)
  if done.any():
    end = min(end, int(np.argmax(done)) + hold_rows + 1)
  end = min(end, n_rows)
  trace = jax.tree_util.tree_map(lambda x: x[:end], trace)
  met = rollout_lib.metrics(cfg, rollout_lib.Result(state=state, trace=None))
  return Recording(trace=trace, qpos=np.concatenate(qpos)[:end], done=done[:end], metrics=met,
                   every=every, scene=cfg.scene, world=world, params=params,
                   maze=instance.maze)


# ---------------------------------------------------------------------------------- frames


def open_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
  """``mujoco.Renderer``, or ``RenderUnavailable`` naming the backend and what to set."""
  backend = os.environ.get("MUJOCO_GL", "") or "glfw (default)"
  try:
    with warnings.catch_warnings():
      warnings.simplefilter("ignore")  # glfw warns before it fails on a headless machine
      return mujoco.Renderer(model, height, width)
  except Exception as err:  # mujoco.FatalError, ImportError, OSError, ... by backend
    msg = str(err).splitlines()[0] if str(err) else type(err).__name__
    raise RenderUnavailable(f"no OpenGL for MuJoCo's renderer (MUJOCO_GL={backend}: {msg}); "
                            f"{GL_HINT}") from None


def available() -> tuple[bool, str]:
  """(True, "") if an offscreen renderer can be created here, else (False, the reason)."""
  try:
    r = open_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8)
  except RenderUnavailable as err:
    return False, str(err)
  r.close()
  return True, ""


def maze_camera(world: scene_lib.World, scene: scene_lib.SceneConfig, distance: float | None = None,
                azimuth: float = 180.0, elevation: float = -60.0) -> mujoco.MjvCamera:
  """A free camera looking at the centre of the maze's walls; the default faces the robot
  from beyond the maze (the maze's long side across a landscape frame)."""
  idx = scene_lib.ids(scene)
  pos = np.asarray(world.geom_pos)[list(idx.wall_geoms)]
  pos = pos[pos[:, 2] > scene_lib.PARK_Z + 1.0]
  lo, hi = pos.min(0), pos.max(0)
  cam = mujoco.MjvCamera()
  cam.type = mujoco.mjtCamera.mjCAMERA_FREE
  cam.lookat[:] = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]
  cam.distance = distance or 1.1 * float(np.max(hi[:2] - lo[:2])) + 0.2
  cam.azimuth, cam.elevation = azimuth, elevation
  return cam


def _add_geom(scn: mujoco.MjvScene, kind: int, size, pos, mat, rgba) -> Any:
  if scn.ngeom >= scn.maxgeom:
    return None
  g = scn.geoms[scn.ngeom]
  mujoco.mjv_initGeom(g, kind, np.asarray(size, float), np.asarray(pos, float),
                      np.asarray(mat, float).reshape(9), np.asarray(rgba, np.float32))
  scn.ngeom += 1
  return g


def decorate(scn: mujoco.MjvScene, x: np.ndarray, u1: np.ndarray | None, k_max: float,
             k_min: float, force: np.ndarray | None, x_des: np.ndarray | None = None,
             ellipsoid_size: float = 0.08, force_scale: float = 0.004,
             min_force: float = 0.5) -> None:
  """Adds the stiffness ellipsoid at ``x``, the force arrow and the x_d dot to a scene.

  The ellipsoid's semi-axes are ``ellipsoid_size`` (m) times (k_max, k_min, k_min) /
  max(k_max, k_min), along (u1, z x u1, z); the arrow is ``force_scale`` m per N of the
  planar force (drawn from ``min_force`` N). ``u1`` or ``force`` None: that geom is left out.
  """
  if u1 is not None:
    u = np.array([u1[0], u1[1], 0.0])
    u /= max(np.linalg.norm(u), 1e-12)
    v = np.array([-u[1], u[0], 0.0])
    mat = np.stack([u, v, [0.0, 0.0, 1.0]], axis=1)
    s = ellipsoid_size / max(k_max, k_min)
    _add_geom(scn, mujoco.mjtGeom.mjGEOM_ELLIPSOID, [s * k_max, s * k_min, s * k_min], x, mat,
              [0.6, 0.15, 0.9, 0.5])
  f = np.zeros(3) if force is None else np.array([force[0], force[1], 0.0])
  if np.linalg.norm(f) >= min_force:
    g = _add_geom(scn, mujoco.mjtGeom.mjGEOM_ARROW, [0.01] * 3, x, np.eye(3), [1.0, 0.75, 0.0, 1.0])
    if g is not None:
      mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.006, np.asarray(x, float),
                           np.asarray(x + force_scale * f, float))
  if x_des is not None:
    p = np.array([x_des[0], x_des[1], x[2]])
    _add_geom(scn, mujoco.mjtGeom.mjGEOM_SPHERE, [0.006] * 3, p, np.eye(3), [0.9, 0.1, 0.1, 1.0])


def draw_maze(scn: mujoco.MjvScene, geometry, rgba=(0.35, 0.55, 0.85, 0.45),
              floor_rgba=(0.92, 0.92, 0.88, 1.0)) -> None:
  """The maze as the paper's boxes (visual only: the walls collide as the scene's capsule
  slabs, whose axis is at mid-height) on a floor plate, as user geoms of a scene."""
  walls = np.asarray(geometry.walls, float)
  t, h, z0 = geometry.wall_thickness, geometry.wall_height, geometry.floor_z
  lo, hi = walls.reshape(-1, 2).min(0) - 0.05, walls.reshape(-1, 2).max(0) + 0.05
  centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, z0 - 0.002])
  _add_geom(scn, mujoco.mjtGeom.mjGEOM_BOX, [(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, 0.002],
            centre, np.eye(3), floor_rgba)
  for x0, y0, x1, y1 in walls:
    yaw = np.arctan2(y1 - y0, x1 - x0)
    c, s = np.cos(yaw), np.sin(yaw)
    mat = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    half = 0.5 * np.hypot(x1 - x0, y1 - y0)
    _add_geom(scn, mujoco.mjtGeom.mjGEOM_BOX, [half + t / 2, t / 2, h / 2],
              [(x0 + x1) / 2, (y0 + y1) / 2, z0 + h / 2], mat, rgba)


def _label(img: np.ndarray, text: str) -> np.ndarray:
  """``text`` in the top-left corner (Pillow, which matplotlib brings; else unchanged)."""
  try:
    from PIL import Image, ImageDraw
  except ImportError:
    return img
  im = Image.fromarray(img)
  draw = ImageDraw.Draw(im)
  draw.rectangle([0, 0, 8 + 6 * len(text), 14], fill=(255, 255, 255))
  draw.text((4, 2), text, fill=(0, 0, 0))
  return np.asarray(im)


def frames(rec: Recording, width: int = 320, height: int = 240,
           camera: mujoco.MjvCamera | None = None, stride: int = 1, label: str = "",
           ellipsoid: bool = True, force: bool = True, walls: bool = True) -> list[np.ndarray]:
  """RGB frames (height, width, 3) of every ``stride``-th row of a recording.

  ``walls``: draw the maze as boxes of its wall height on a floor plate (``draw_maze``);
  the scene's own wall geoms (capsule slabs) are drawn too.

  Raises:
    RenderUnavailable: no OpenGL context (before any frame is rendered).
  """
  model = scene_lib.c_model(rec.scene, rec.world)
  model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
  model.vis.global_.offheight = max(model.vis.global_.offheight, height)
  data = mujoco.MjData(model)
  cam = camera or maze_camera(rec.world, rec.scene)
  site = scene_lib.ids(rec.scene).tcp_site
  k_max, k_min = float(rec.params.k_max), float(rec.params.k_min)
  tr = rec.trace
  geometry = catalog.geometry(rec.maze) if rec.maze and walls else None
  out = []
  renderer = open_renderer(model, height, width)
  try:
    for i in range(0, len(rec), stride):
      data.qpos[:] = rec.qpos[i]
      mujoco.mj_forward(model, data)
      renderer.update_scene(data, cam)
      if geometry is not None:
        draw_maze(renderer.scene, geometry)
      x = data.site_xpos[site].copy()
      decorate(renderer.scene, x, np.asarray(tr.u1[i, 0]) if ellipsoid else None, k_max, k_min,
               np.asarray(tr.f_est[i, 0]) if force else None, np.asarray(tr.x_des[i, 0]))
      img = renderer.render().copy()
      mode = modes_lib.NAMES[int(tr.mode[i, 0])]
      text = f"{label}  t = {float(tr.t[i, 0]):5.1f} s  {mode}".strip()
      out.append(_label(img, text))
  finally:
    renderer.close()
  return out


# ----------------------------------------------------------------------------------- files


def write_video(images: Sequence[np.ndarray], path: str | Path, fps: float = 12.0) -> Path:
  """Writes frames as a GIF (imageio) or, for ``.mp4``, an H.264 MP4 (the ffmpeg program)."""
  path = Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  if not images:
    raise ValueError("write_video: no frames")
  if path.suffix.lower() == ".gif":
    try:
      import imageio.v3 as iio
    except ImportError as err:
      raise RuntimeError("GIF needs imageio: pip install 'mjx-explorer[notebooks]'") from err
    iio.imwrite(path, np.stack(images), extension=".gif", duration=1000.0 / fps, loop=0)
    return path
  if path.suffix.lower() == ".mp4":
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
      raise RuntimeError("MP4 needs the ffmpeg program (apt-get install ffmpeg); or write .gif")
    h, w = images[0].shape[:2]
    cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
           "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
           "-pix_fmt", "yuv420p", "-c:v", "libx264", str(path)]
    subprocess.run(cmd, input=np.stack(images).astype(np.uint8).tobytes(), check=True)
    return path
  raise ValueError(f"write_video: {path.suffix!r}: write .gif or .mp4")
