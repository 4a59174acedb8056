"""The floating peg on a few instances, for tests that watch one rollout's contact.

One place builds the rollout config, the model, the per-instance worlds and the keys of a
small batch, and one scan records, per lane and control step, the peg's position and the
true contact force on it (``sensing.true_contact_force``: MuJoCo's contact forces summed on
the peg's geom, the oracle the estimate is checked against).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import jax
import numpy as np

from mjx_explorer.control import sensing
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import scene as scene_lib


STRAIGHT = """\
name = "straight"
channel_width = 0.045
wall_thickness = 0.01
wall_height = 0.04
origin = [0.45, -0.1]
heading = 90.0
segments = [{{ line = 0.25 }}]

[[clutter]]
at = 0.04
radius = 0.004
length = 0.02
angle = 0.0
{extra}
"""
"""A straight channel with one screw lying along it, 40 mm in (``extra``: its own fields,
as ``mass = ...`` / ``friction = ...`` lines)."""


class PegBatch(NamedTuple):
  cfg: rollout_lib.RolloutConfig
  m: object
  worlds: scene_lib.World
  keys: jax.Array


def make(insts: Sequence[instances_lib.Instance], duration: float,
         robot: str = "peg", **options) -> PegBatch:
  """The batch of ``insts`` in the one scene that holds them all (``options``: the scene's,
  ``scene.SceneConfig``)."""
  cfg = rollout_lib.RolloutConfig(scene=instances_lib.scene_for(insts, robot=robot, **options),
                                  duration=duration)
  return PegBatch(cfg, scene_lib.put_model(cfg.scene), instances_lib.worlds(cfg.scene, insts),
                  instances_lib.keys(insts))


def contact_trace(b: PegBatch, p) -> tuple[np.ndarray, np.ndarray]:
  """Per lane and control step: the peg body's position (n, T, 3) and the true contact
  force on its geom (n, T, 3), under the (unbatched) Params ``p``."""
  peg = scene_lib.ids(b.cfg.scene).peg_geom

  def one(world, key):
    def body(s, _):
      s, _ = rollout_lib.control_step(b.cfg, b.m, world, p, s)
      f = sensing.true_contact_force(scene_lib.with_world(b.m, world), s.d, peg)
      return s, (s.d.qpos[:3], f)
    s0 = rollout_lib.init_state(b.cfg, b.m, world, key)
    return jax.lax.scan(body, s0, None, length=b.cfg.n_steps)[1]

  x, f = jax.jit(jax.vmap(one))(b.worlds, b.keys)
  return np.asarray(x), np.asarray(f)
