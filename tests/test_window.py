"""Wall window (world/window.py): the JAX slot fields equal the scene's NumPy ones; the
nearest-wall choice equals a brute-force NumPy sort; the overflow count is honest."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer.study import instances
from mjx_explorer.world import scene, window
from mjx_explorer.world import catalog


def _walls(geometry, pad: int = 0, wall_geom: str = "capsule") -> window.Walls:
  walls = window.walls_of(geometry, len(geometry.walls) + pad, wall_geom)
  return jax.tree_util.tree_map(jnp.asarray, walls)


@pytest.mark.parametrize("wall_geom", ["capsule", "box"])
def test_gathered_rows_are_the_scene_wall_fields_and_keep_the_maze_order(wall_geom):
  """The window's rows are the full scene's fill, bit for bit, and the nearest walls come
  in the maze's order (so the slots keep the full scene's relative contact order)."""
  g = catalog.geometry("maze1")
  n = len(g.walls) + 3  # three parked slots
  cfg = scene.SceneConfig(robot="peg", n_walls=n, wall_geom=wall_geom)
  want = scene.wall_fields(cfg, g)
  walls = _walls(g, pad=3, wall_geom=wall_geom)
  got = window.gather(walls, jnp.arange(n))
  for k in ("pos", "quat", "size", "rbound", "aabb"):
    np.testing.assert_array_equal(np.asarray(got[k]), want[k].astype(np.float32), err_msg=k)
  idx, _, _ = window.nearest(walls, jnp.asarray(g.centerline[5], jnp.float32), 8, 0.05)
  assert np.all(np.diff(np.asarray(idx)) > 0)


def test_nearest_equals_a_numpy_sort_and_vmap_equals_a_loop():
  g = catalog.geometry("maze2")
  walls = _walls(g, pad=5)
  rng = np.random.default_rng(0)
  points = np.asarray(g.centerline)[rng.integers(0, len(g.centerline), 12)]
  points = points + rng.uniform(-0.01, 0.01, points.shape)
  k, reach = 8, 0.06
  idx_b, valid_b, over_b = jax.vmap(lambda p: window.nearest(walls, p, k, reach))(
      jnp.asarray(points, jnp.float32))
  seg = np.asarray(g.walls)
  for j, p in enumerate(points):
    # NumPy oracle: distance to each segment's surface, sorted.
    a, b = seg[:, :2], seg[:, 2:]
    t = np.clip(np.sum((p - a) * (b - a), -1) / np.sum((b - a) ** 2, -1), 0, 1)
    d = np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=-1) - g.wall_thickness / 2
    order = np.argsort(d)[:k]
    assert set(np.asarray(idx_b[j]).tolist()) == set(order.tolist())
    assert bool(np.all(valid_b[j]))
    assert int(over_b[j]) == int(np.sum(d < reach) > k)
    idx, _, over = window.nearest(walls, jnp.asarray(p, jnp.float32), k, reach)
    np.testing.assert_array_equal(np.asarray(idx), np.asarray(idx_b[j]))


def test_padding_is_chosen_only_after_every_real_wall_and_overflow_counts():
  g = catalog.geometry("l_corner")
  walls = _walls(g, pad=6)
  n = len(g.walls)
  idx, valid, over = window.nearest(walls, jnp.asarray(g.entry, jnp.float32), n + 4, 10.0)
  assert set(np.asarray(idx)[np.asarray(valid)].tolist()) == set(range(n))
  assert int(np.sum(np.asarray(valid))) == n and int(over) == 0
  # Fewer slots than walls within reach: an overflow.
  _, _, over = window.nearest(walls, jnp.asarray(g.entry, jnp.float32), 2, 10.0)
  assert int(over) == 1


def test_reach_bound():
  assert window.reach(100, 0.001, 0.015) == pytest.approx(0.5 * 0.1 + 0.015 + 0.01)
  assert math.isclose(window.reach(0, 0.001, 0.015, margin=0.0), 0.015)


def _run(scene_cfg, insts, duration):
  from mjx_explorer import params
  from mjx_explorer.loop import rollout
  from mjx_explorer.loop import runner as runner_lib
  cfg = rollout.RolloutConfig(scene=scene_cfg, duration=duration)
  met, _ = runner_lib.Runner(cfg).run(instances.worlds(scene_cfg, insts),
                                      params.make("self-tuning"), instances.keys(insts))
  return met


def test_window_holding_every_wall_is_the_full_scene_bit_for_bit_over_8_s():
  """K = the scene's wall slots: every maze wall is in the window, in the maze's order, with
  the full scene's own slot fields: the same model. Over 8 s the rollout is the full
  scene's bit for bit. (Before the rows were gathered, fields computed in float32 JAX
  differed by an ulp and maze 1's trajectory parted at 5.6 s, where the peg grazes a wall at
  |dist| ~ 1e-8 m.) Over longer runs the two programs part by rounding: XLA compiles the
  window's loop-carried slot fields into another program than the full scene's constant
  ones (a 30 s batch of four mazes: CT of two instances 0.05-0.1 s apart)."""
  import dataclasses
  insts = [instances.Instance("maze1", lateral=0.003, heading=2.0, seed=1)]
  full = instances.scene_for(insts, robot="peg")
  a = _run(full, insts, 8.0)
  b = _run(dataclasses.replace(full, window=full.n_walls), insts, 8.0)
  for k in ("f_avg", "f_peak", "dx_max", "ed", "x_final", "e_dissipated"):
    np.testing.assert_array_equal(b[k], a[k], err_msg=k)


def test_windowed_scene_gives_the_full_scene_outcomes():
  """The same instances with every wall in a slot and with an 8-slot window (mazes of 5 to
  35 walls): the same outcome for each, metrics within the tolerance of rounding (the
  solver's sums run over fewer rows), and no overflow. A sample this small can agree where
  a wide one would not: rounding changes the outcome of rounding-sensitive instances
  (docs/BENCHMARKS.md, "Wall window"); these three are not."""
  import dataclasses
  insts = [instances.Instance("l_corner", lateral=0.004, seed=1),
           instances.Instance("maze2", lateral=-0.003, heading=2.0, seed=2),
           instances.Instance("maze3", lateral=0.002, seed=3)]
  full = instances.scene_for(insts, robot="peg")
  assert max(len(catalog.geometry(i.maze).walls) for i in insts) > 8
  win = dataclasses.replace(full, window=8)
  a, b = _run(full, insts, 30.0), _run(win, insts, 30.0)
  np.testing.assert_array_equal(b["window_overflow"], 0)
  np.testing.assert_array_equal(a["outcome"], b["outcome"])
  for k, tol in (("ct", 0.05), ("ed", 0.005), ("f_avg", 0.3), ("dx_max", 0.003)):
    np.testing.assert_allclose(b[k], a[k], atol=tol, err_msg=k)


@pytest.mark.parametrize("bad", [{"window": -1}, {"window": 8, "window_every": 0}])
def test_bad_window_options_are_refused(bad):
  with pytest.raises(ValueError, match="^window:"):
    scene.SceneConfig(robot="peg", **bad)
