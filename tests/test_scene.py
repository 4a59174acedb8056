"""Batched scenes: many mazes in one compiled program; walls where the maze says."""

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import maze
from mjx_explorer.world import scene
from mjx_explorer.world import catalog

MAZES = ["maze1", "maze2", "maze3", "l_corner", "maze1_cluttered"] + [f"gen:{s}" for s in range(5)]


def _segment_of(pos, quat, size, wall_geom):
  """Wall centre segment (x0, y0, x1, y1) from a geom pose (NumPy)."""
  mat = np.zeros(9)
  mujoco.mju_quat2Mat(mat, np.asarray(quat, float))
  mat = mat.reshape(3, 3)
  axis = mat[:, 2] if wall_geom == "capsule" else mat[:, 0]
  half = size[1] if wall_geom == "capsule" else size[0] - 0.005
  p0, p1 = pos - half * axis, pos + half * axis
  return np.array([p0[0], p0[1], p1[0], p1[1]])


@pytest.mark.parametrize("wall_geom", ["capsule", "box"])
def test_wall_fields_reproduce_the_maze_walls(wall_geom):
  g = catalog.geometry("maze1")
  cfg = scene.SceneConfig(robot="peg", n_walls=40, wall_geom=wall_geom)
  f = scene.wall_fields(cfg, g)
  for i, w in enumerate(g.walls):
    seg = _segment_of(f["pos"][i], f["quat"][i], f["size"][i], wall_geom)
    ok = np.allclose(seg, w, atol=1e-9) or np.allclose(seg, [w[2], w[3], w[0], w[1]], atol=1e-9)
    assert ok, (i, seg, w)
    assert f["pos"][i, 2] == pytest.approx(g.floor_z + g.wall_height / 2)
  assert np.all(f["pos"][len(g.walls):, 2] == scene.PARK_Z)


def test_batch_of_64_with_10_mazes_in_one_compiled_program():
  instances = [instances_lib.Instance(MAZES[i % len(MAZES)], lateral=0.001 * (i % 5))
               for i in range(64)]
  cfg = instances_lib.scene_for(instances, robot="peg")
  assert cfg.n_clutter == 4
  worlds = instances_lib.worlds(cfg, instances)
  m = scene.put_model(cfg)
  mb, axes = scene.batched_model(m, worlds)
  traces = []

  def step_n(m_i, world):
    traces.append(1)
    d = scene.init_data(m_i, world)
    d = jax.lax.fori_loop(0, 5, lambda _, d: mjx.step(m_i, d), d)
    return d.geom_xpos, d.geom_xmat, d.qpos

  fn = jax.jit(jax.vmap(step_n, in_axes=(axes, 0)))
  xpos, xmat, qpos = fn(mb, worlds)
  fn(mb, worlds)  # same shapes: no retrace
  assert len(traces) == 1
  ids = scene.ids(cfg)
  for i, inst in enumerate(instances):
    g = catalog.geometry(inst.maze)
    for j, w in enumerate(g.walls):
      k = ids.wall_geoms[j]
      seg = _segment_of(np.asarray(xpos[i, k]), _mat2quat(np.asarray(xmat[i, k])),
                        np.asarray(worlds.geom_size[i, k]), cfg.wall_geom)
      ok = (np.allclose(seg, w, atol=1e-5) or
            np.allclose(seg, [w[2], w[3], w[0], w[1]], atol=1e-5))
      assert ok, (inst.maze, j)
    for j in range(len(g.walls), cfg.n_walls):
      assert float(xpos[i, ids.wall_geoms[j], 2]) == pytest.approx(scene.PARK_Z)
    # The peg starts at the maze entry (shifted sideways by the instance's offset).
    x0, _ = scene.start_pose(g, inst.lateral)
    np.testing.assert_allclose(np.asarray(qpos[i, :3]), x0, atol=1e-3)


def _mat2quat(mat):
  q = np.zeros(4)
  mujoco.mju_mat2Quat(q, mat.reshape(9).astype(float))
  return q


def test_floating_peg_contact_force_matches_stiffness_and_mujoco_c():
  """docs/FACTS.md: a 1000 N/m push into a wall settles at F = K (x_d - x); MJX agrees with C."""
  g = catalog.geometry("l_corner")
  cfg = scene.SceneConfig(robot="peg", n_walls=8)
  world = scene.make_world(cfg, g)
  m = scene.with_world(scene.put_model(cfg), jax.tree_util.tree_map(jnp.asarray, world))
  # Push sideways (+x normal of the entry channel's right wall) with a spring of 1000 N/m.
  normal = np.array([g.entry_dir[1], -g.entry_dir[0], 0.0])
  x_des = np.asarray(world.x0) + 0.04 * normal  # 40 mm beyond the start: into the wall
  k, c = 1000.0, 2 * math.sqrt(1000.0 * 2.0)

  def ctrl(qpos, qvel):
    return k * (x_des - qpos[:3]) - c * qvel[:3] + np.array([0, 0, 2.0 * 9.81])

  @jax.jit
  def run(d):
    def body(_, d):
      return mjx.step(m, d.replace(ctrl=ctrl(d.qpos, d.qvel)))
    return jax.lax.fori_loop(0, 1500, body, d)

  d = run(scene.init_data(m, jax.tree_util.tree_map(jnp.asarray, world)))
  f_expected = k * (x_des - np.asarray(d.qpos[:3]))
  np.testing.assert_allclose(-np.asarray(d.qfrc_constraint[:3]), f_expected, atol=0.3)
  assert 5.0 < np.linalg.norm(f_expected) < 40.0  # in contact, force from the spring
  from mjx_explorer.control import sensing
  m2 = scene.with_world(scene.put_model(cfg), jax.tree_util.tree_map(jnp.asarray, world))
  f_true = sensing.true_contact_force(m2, mjx.forward(m2, d), scene.ids(cfg).peg_geom)
  np.testing.assert_allclose(np.asarray(f_true), -f_expected, atol=0.3)
  # MuJoCo C from the same state agrees on the constraint force.
  mc = scene.c_model(cfg, world)
  dc = mujoco.MjData(mc)
  dc.qpos[:], dc.qvel[:] = np.asarray(d.qpos), np.asarray(d.qvel)
  dc.ctrl[:] = np.asarray(ctrl(np.asarray(d.qpos), np.asarray(d.qvel)))
  mujoco.mj_forward(mc, dc)
  dm = mjx.forward(m2, d.replace(ctrl=jnp.asarray(dc.ctrl, jnp.float32)))
  np.testing.assert_allclose(np.asarray(dm.qfrc_constraint[:3]), dc.qfrc_constraint[:3], atol=0.1)


def test_generated_mazes_fit_and_differ():
  gs = [catalog.geometry(f"gen:{s}") for s in range(8)]
  assert len({round(g.length, 6) for g in gs}) == 8
  for g in gs:
    cfg = scene.SceneConfig(robot="peg", n_walls=catalog.wall_slots([f"gen:0"]) + 64)
    assert len(g.walls) <= cfg.n_walls
    assert maze.is_past_exit(g, g.exit + 0.01 * g.exit_dir)


def test_host_exit_test_is_the_rollouts():
  """``maze.is_past_exit`` (NumPy) and ``metrics.past_exit`` (the rollout's, exact logic)
  agree on points around the exit of every shipped planar maze, 2 mm clear of the gate."""
  from mjx_explorer.loop import metrics
  rng = np.random.default_rng(0)
  for name in maze.shipped_names():
    g = catalog.geometry(name)
    side = np.array([-g.exit_dir[1], g.exit_dir[0]])
    along, across = rng.uniform(-0.05, 0.05, 200), rng.uniform(-0.2, 0.2, 200)
    keep = (np.abs(along) > 0.002) & (np.abs(np.abs(across) - 4 * g.exit_halfwidth) > 0.002)
    pts = g.exit + along[keep, None] * g.exit_dir + across[keep, None] * side
    host = maze.is_past_exit(g, pts)
    traced = jax.vmap(lambda x: metrics.past_exit(g, x))(jnp.asarray(pts, jnp.float32))
    np.testing.assert_array_equal(host, np.asarray(traced), err_msg=name)
    assert host.any() and not host.all()


@pytest.mark.slow  # a 7 s cluttered-maze rollout compiled for its own scene (the suite's budget)
def test_screws_are_pushed_and_the_cluttered_scene_stays_finite():
  from mjx_explorer import params
  from mjx_explorer.loop import rollout
  inst = [instances_lib.Instance("maze1_cluttered")]
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for(inst, robot="peg"), duration=7.0,
                              trace_every=100)
  m = scene.put_model(cfg.scene)
  worlds = instances_lib.worlds(cfg.scene, inst)
  state = jax.jit(rollout.init_batch, static_argnums=0)(cfg, m, worlds, instances_lib.keys(inst))
  res = jax.jit(rollout.advance, static_argnums=(0, 5))(
      cfg, m, worlds, params.make("self-tuning"), state, 7000)
  qpos = np.asarray(res.state.d.qpos[0])
  assert np.all(np.isfinite(qpos)) and np.all(np.isfinite(np.asarray(res.trace.x)))
  first_screw = qpos[3:6]  # x, y, yaw of the screw nearest the entry (0.10 m in)
  assert np.linalg.norm(first_screw[:2]) > 0.005, "the peg did not push the first screw"
