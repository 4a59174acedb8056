"""The closed loop in a 3-D maze (issue 29; docs/MAZES_3D.md): the planner on 3-vectors in
the rollout, the maze's slabs in the scene's box wall slots, the exit in 3-D.

Each test compiles a rollout (about 80 s on the 2-core CPU), so both are slow; their parts
are covered fast by tests/test_planner3d.py (the planner on 3-vectors, its planar special
case, gamma and the floor's force at a shaft's foot) and tests/test_maze3d.py (the slabs in
the scene: free on the axis, touching at the walls, MuJoCo C). Planar mazes keep the planar
program: tests/test_regression.py -k first_chunk.
"""

from __future__ import annotations

import jax
import numpy as np
import pytest

from mjx_explorer import params as params_lib
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.world import maze as maze_lib
from mjx_explorer.world import maze3d, scene, worlds


def _run(name: str, duration: float, profile: str = "self-tuning"):
  geom = maze_lib.build(maze_lib.load(maze_lib.MAZE_DIR / "3d" / f"{name}.toml"))
  cfg_s = scene.SceneConfig(robot="peg", n_walls=16, wall_geom="box")
  cfg = rollout_lib.RolloutConfig(scene=cfg_s, duration=duration, trace_every=100)
  worlds = scene.stack([worlds.make_world(cfg_s, geom)])
  res = jax.jit(lambda w, k: rollout_lib.rollout(cfg, scene.put_model(cfg_s), w,
                                                 params_lib.make(profile), k))(
      worlds, jax.random.split(jax.random.PRNGKey(0), 1))
  return geom, rollout_lib.metrics(cfg, res), np.asarray(res.trace.x)[:, 0]


@pytest.mark.slow
def test_a_vertical_shaft_is_explored_by_the_exact_planner():
  """The floating peg, exact planner, self-tuning profile: it reaches the shaft's foot, is
  stuck against the far wall, bounces up the shaft (gamma) and leaves through the exit on
  top, 0.10 m higher (CPU scale: one start)."""
  geom, met, x = _run("shaft", 14.0)
  assert bool(met["success"][0]) and int(met["outcome"][0]) == 0
  assert x[:, 2].max() - geom.entry[2] >= 0.09
  assert met["x_final"][0][2] > geom.exit[2] - 0.02  # on the upper level at the end


@pytest.mark.slow
def test_a_ramp_is_climbed():
  """Algorithm 1 turns the direction up the ramp: r_nd between the two force thresholds is
  the peg's slide along the rising floor."""
  geom, met, x = _run("ramp", 14.0)
  assert bool(met["success"][0])
  assert x[:, 2].max() - geom.entry[2] >= 0.055
