"""The world of a 3-D maze (``world.maze3d``): the scene's model, its box wall slots holding
the maze's slabs, the peg vertical on the channel's axis (issue 29; docs/MAZES_3D.md).

``worlds.make_world`` hands a ``maze3d.Geometry3`` here; the returned ``scene.World`` has the
planar world's fields, with three-vectors where the planar one has plan vectors: ``heading``
(3,) the unit entry direction (level), ``exit`` and ``exit_dir`` (3,). Its size (3) is the
static switch the loop reads (``dim``). The z set-point ``z_des`` is the entry's height, unused
by a 3-D loop (the planner's x_d has its own z).

Orientation: the tool is held vertical (``scene.ROT_DOWN``, the IK's target) in every piece,
ramps and shafts included: a fixed tool orientation, which the reach band
``limits.REACH_Z`` and the height bounds (``limits.slope_problem``) are made for.
"""

from __future__ import annotations

import math

import numpy as np

from mjx_explorer.world import maze3d
from mjx_explorer.world import scene as scene_lib


def dim(world) -> int:
  """2 for a planar world, 3 for a 3-D maze's: the size of ``World.heading`` (static)."""
  return int(np.shape(world.heading)[-1])


def start_pose(geometry: maze3d.Geometry3, lateral: float = 0.0, heading_deg: float = 0.0
               ) -> tuple[np.ndarray, np.ndarray]:
  """Start tool centre point (3,) and unit heading (3,): the entry point on the channel's
  axis shifted ``lateral`` (m, + = left) across it, the level entry direction turned by
  ``heading_deg`` (deg) in plan."""
  e = np.asarray(geometry.heading, float)
  normal = np.array([-e[1], e[0], 0.0])
  c, s = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
  heading = np.array([c * e[0] - s * e[1], s * e[0] + c * e[1], 0.0])
  return np.asarray(geometry.entry, float) + lateral * normal, heading


def make_world(config: scene_lib.SceneConfig, geometry: maze3d.Geometry3, lateral: float = 0.0,
               heading_deg: float = 0.0, floor_gap: float | None = None,
               **contact_values: float | None) -> scene_lib.World:
  """The per-instance world of a 3-D maze (``scene.make_world``'s arguments).

  Raises:
    ValueError: a scene that cannot hold the maze (capsule walls, a wall window, too few
      slots), ``floor_gap`` (the peg rides the channel's axis, not a floor), or a start the
      IK does not reach.
  """
  if config.wall_geom != "box":
    raise ValueError("wall_geom: a 3-D maze's floor and ceiling slabs need box wall slots "
                     "(SceneConfig(wall_geom='box'))")
  if config.window:
    raise ValueError("window: the wall window is planar; a 3-D maze needs the full scene")
  if floor_gap is not None:
    raise ValueError("floor_gap: not for a 3-D maze (its floors are slabs; the peg starts on "
                     "the channel's axis)")
  mc = scene_lib.model(config)
  idx = scene_lib.ids(config)
  x0, heading = start_pose(geometry, lateral, heading_deg)
  walls = maze3d.slot_fields(config.n_walls, geometry)
  fields = scene_lib.contact_fields(config, **contact_values)
  geom_pos, geom_quat = mc.geom_pos.copy(), mc.geom_quat.copy()
  geom_size, geom_rbound = mc.geom_size.copy(), mc.geom_rbound.copy()
  geom_aabb = mc.geom_aabb.copy()
  w = list(idx.wall_geoms)
  geom_pos[w], geom_quat[w], geom_size[w] = walls["pos"], walls["quat"], walls["size"]
  geom_rbound[w], geom_aabb[w] = walls["rbound"], walls["aabb"]
  screws = scene_lib.screw_fields(config, geometry) if config.n_clutter else {}
  return scene_lib.World(
      geom_pos=geom_pos, geom_quat=geom_quat, geom_size=geom_size, geom_rbound=geom_rbound,
      geom_aabb=geom_aabb, **fields, **screws, body_pos=mc.body_pos.copy(),
      **scene_lib.start_state(config, mc, x0),
      x0=x0, heading=heading, exit=np.asarray(geometry.exit, float),
      exit_dir=np.asarray(geometry.exit_dir, float),
      exit_halfwidth=np.asarray(geometry.exit_halfwidth, float),
      length=np.asarray(geometry.length, float), z_des=np.asarray(x0[2], float),
      walls=None)
