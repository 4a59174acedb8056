"""Wall window: the K walls nearest the peg, gathered into K model slots (pure, jit-able).

A maze of any number of walls is kept as data (``Walls``) outside the MJX model; the model
has only K wall slots. Every refresh the K walls nearest the peg fill the slots, so the
collision and constraint work per step is that of K walls, whatever the maze's length.

Reach: between two refreshes (``n`` control steps of ``dt``) the peg moves at most
``v_max n dt``; a wall can be touched before the next refresh only if its distance from the
peg's axis is below ``reach = v_max n dt + peg radius + margin``. A refresh at which more
than K walls lie within the reach counts as an overflow (``window_overflow``): then the
window may miss a wall, and the metric says so.

The slot fields (pose, size, bounding radius, local AABB) are computed once per wall with
NumPy by ``wall_fields``, the function that fills the full scene, and a refresh gathers
them; the selected walls keep the maze's order. With K at least the maze's wall count the
windowed model is therefore the full-scene model; its rollout is the full scene's bit for
bit over the first seconds and parts by compiler rounding later (tests/test_window.py). The
scene uses the window when ``SceneConfig.window`` > 0 (docs/BENCHMARKS.md, "Wall window").
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_explorer import pytree

PARK_Z = -5.0
"""Height of an empty slot, m (the scene's parked slots)."""

V_MAX = 0.5
"""Speed bound of the peg, m/s: ten times v_constB (0.05 m/s); a peg released from a 60 N
spring of 300 N/m moves at most sqrt(k/m) * 0.2 m ~ 0.4 m/s on the floating peg's 2 kg."""

MARGIN = 0.01
"""Extra distance in the reach, m."""


def reach(n_steps: int, dt: float, radius: float, v_max: float = V_MAX,
          margin: float = MARGIN) -> float:
  """Distance within which a wall can be touched before the next refresh, m."""
  return v_max * n_steps * dt + radius + margin


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
  """Quaternion product a b (MuJoCo's, float64)."""
  out = np.zeros(4)
  mujoco.mju_mulQuat(out, a, b)
  return out


def wall_fields(n: int, wall_geom: str, geometry) -> dict[str, np.ndarray]:
  """Pose, size, bounding radius and local AABB of ``n`` wall slots holding one maze's walls
  (NumPy, float64; the rest parked): the full scene's fill and the window's wall rows."""
  walls = np.asarray(geometry.walls, float)
  if len(walls) > n:
    raise ValueError(f"n_walls: maze needs {len(walls)} wall slots, scene has {n}")
  t, height = geometry.wall_thickness, geometry.wall_height
  pos = np.tile([0.0, 0.0, PARK_Z], (n, 1))
  quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
  size = np.tile([0.001, 0.001, 0.001], (n, 1))
  for i, (x0, y0, x1, y1) in enumerate(walls):
    half = 0.5 * math.hypot(x1 - x0, y1 - y0)
    yaw = math.atan2(y1 - y0, x1 - x0)
    pos[i] = [(x0 + x1) / 2, (y0 + y1) / 2, geometry.floor_z + height / 2]
    q_yaw = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    if wall_geom == "capsule":
      q_y = np.array([math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0])  # local z -> x
      quat[i] = quat_mul(q_yaw, q_y)
      size[i] = [t / 2, half, 0.0]
    else:
      quat[i] = q_yaw
      size[i] = [half + t / 2, t / 2, height / 2]
  if wall_geom == "capsule":
    rbound = size[:, 0] + size[:, 1]
    aabb = np.concatenate([np.zeros((n, 3)), np.stack(
        [size[:, 0], size[:, 0], size[:, 1] + size[:, 0]], -1)], -1)
  else:
    rbound = np.linalg.norm(size, axis=-1)
    aabb = np.concatenate([np.zeros((n, 3)), size], -1)
  return {"pos": pos, "quat": quat, "size": size, "rbound": rbound, "aabb": aabb}


@pytree.dataclass
class Walls:
  """A whole maze's walls, padded to a fixed count W (leaves may carry a batch axis).

  Besides the centre lines (for the nearest-wall choice) it holds each wall's slot fields,
  computed once by ``wall_fields``, the very function (and float64 arithmetic) that fills
  the full scene's slots: a refresh gathers rows, so a wall in a window slot is bitwise the
  same geom as in the full scene. Padding rows hold a parked slot.

  Attributes:
    segments: (W, 4) wall centre lines x0, y0, x1, y1, m.
    valid: (W,) bool; padding rows are False.
    thickness: scalar, m (``maze.Geometry.wall_thickness``).
    pos, quat, size, rbound, aabb: (W, 3), (W, 4), (W, 3), (W,), (W, 6): the slot fields
      of each wall (``wall_fields``).
  """

  segments: jax.Array
  valid: jax.Array
  thickness: jax.Array
  pos: jax.Array
  quat: jax.Array
  size: jax.Array
  rbound: jax.Array
  aabb: jax.Array


def segment_distance(segments: jax.Array, p: jax.Array) -> jax.Array:
  """Planar distance (W,) from point ``p`` (2,) to each segment of ``segments`` (W, 4), m."""
  a, b = segments[:, :2], segments[:, 2:]
  ab = b - a
  t = jnp.clip(jnp.sum((p - a) * ab, -1) / jnp.maximum(jnp.sum(ab * ab, -1), 1e-12), 0.0, 1.0)
  closest = a + t[:, None] * ab
  return jnp.sqrt(jnp.sum((p - closest) ** 2, -1))


def nearest(walls: Walls, p: jax.Array, k: int, reach_m: float
            ) -> tuple[jax.Array, jax.Array, jax.Array]:
  """The ``k`` walls nearest ``p`` (2,): (indices (k,), selected valid (k,), overflow).

  Distance is to the wall's surface (centre line less half the thickness); padding rows
  are never chosen before a real wall. ``overflow`` (int32) is 1 if more than ``k`` real
  walls lie within ``reach_m``, else 0.
  """
  valid = jnp.asarray(walls.valid).astype(bool)  # stacked worlds hold it as float32
  dist = segment_distance(walls.segments, p) - 0.5 * walls.thickness
  dist = jnp.where(valid, dist, jnp.inf)
  _, idx = jax.lax.top_k(-dist, k)
  idx = jnp.sort(idx)  # the maze's own order: slot rows keep the full scene's relative order
  within = jnp.sum((dist < reach_m) & valid)
  return idx, valid[idx], (within > k).astype(jnp.int32)


def walls_of(geometry, capacity: int, wall_geom: str) -> Walls:
  """The ``Walls`` of a ``maze.Geometry`` padded to ``capacity`` rows (NumPy leaves).

  Raises:
    ValueError: the maze has more walls than ``capacity``.
  """
  seg = np.asarray(geometry.walls, np.float64).reshape(-1, 4)
  if len(seg) > capacity:
    raise ValueError(f"n_walls: maze needs {len(seg)} walls, the window's maze capacity is "
                     f"{capacity}")
  pad = np.zeros((capacity - len(seg), 4))
  return Walls(segments=np.concatenate([seg, pad]), valid=np.arange(capacity) < len(seg),
               thickness=np.asarray(geometry.wall_thickness, float),
               **wall_fields(capacity, wall_geom, geometry))


def gather(walls: Walls, idx: jax.Array) -> dict[str, jax.Array]:
  """Slot fields (pos, quat, size, rbound, aabb) of walls ``idx`` (k,): rows of ``walls``."""
  return {k: getattr(walls, k)[idx] for k in ("pos", "quat", "size", "rbound", "aabb")}


SLOT_FIELDS = ("geom_pos", "geom_quat", "geom_size", "geom_rbound", "geom_aabb")
"""The model fields a refresh rewrites (their wall-slot rows)."""


@pytree.dataclass
class Slots:
  """The window's part of the rollout state (one instance): the ``SLOT_FIELDS`` of every
  geom as the last refresh left them, and ``overflow``, the number of refreshes so far at
  which more walls than slots lay within the reach (int32)."""

  geom_pos: jax.Array
  geom_quat: jax.Array
  geom_size: jax.Array
  geom_rbound: jax.Array
  geom_aabb: jax.Array
  overflow: jax.Array

  def fields(self) -> dict[str, jax.Array]:
    return {k: getattr(self, k) for k in SLOT_FIELDS}


def slots_of(world) -> Slots:
  """The window state at t = 0: the world's own slot fields (``make_world`` filled them)."""
  return Slots(**{k: getattr(world, k) for k in SLOT_FIELDS}, overflow=jnp.int32(0))


def refresh(slots: Slots, walls: Walls, xy: jax.Array, wall_geoms: tuple[int, ...],
            reach_m: float) -> Slots:
  """The wall slots refilled with the walls nearest ``xy`` (2,), the peg's position (one
  instance; vmap for a batch); ``overflow`` counts this refresh if it overflowed."""
  idx, _, over = nearest(walls, xy, len(wall_geoms), reach_m)
  f = gather(walls, idx)
  rows = jnp.asarray(wall_geoms)
  new = {k: getattr(slots, k).at[rows].set(f[k[5:]].astype(getattr(slots, k).dtype))
         for k in SLOT_FIELDS}
  return Slots(**new, overflow=slots.overflow + over)
