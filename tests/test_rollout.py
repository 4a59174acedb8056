"""Closed loop: vmap equals a loop; force estimate from joint torques equals the contact force."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import params
from mjx_explorer.control import controller
from mjx_explorer.control import kinematics
from mjx_explorer.loop import metrics
from mjx_explorer.loop import rollout
from mjx_explorer.planning import fsm as planner
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.world import robot
from mjx_explorer.world import scene
from mjx_explorer.world import catalog


def _setup(robot_kind, instances, duration, trace_every=0):
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for(instances, robot=robot_kind),
                              duration=duration, trace_every=trace_every, block=250)
  return cfg, instances_lib.worlds(cfg.scene, instances), instances_lib.keys(instances)


def test_batched_rollout_equals_loop_of_single_rollouts():
  instances = [instances_lib.Instance("l_corner", lateral=0.004 * i, heading=2.0 * i, seed=i)
               for i in range(3)]
  ps = [params.make(p, noise_std=0.2) for p in ("high", "low", "self-tuning")]
  cfg, worlds, keys = _setup("peg", instances, duration=3.0)
  m = scene.put_model(cfg.scene)
  run = jax.jit(lambda w, p, k: rollout.rollout(cfg, m, w, p, k))
  batched = run(worlds, params.stack(ps), keys)
  met = rollout.metrics(cfg, batched)
  for i in range(3):
    one = jax.tree_util.tree_map(lambda a: a[i:i + 1], worlds)
    single = run(one, params.stack([ps[i]]), keys[i:i + 1])
    np.testing.assert_allclose(np.asarray(single.state.d.qpos[0]),
                               np.asarray(batched.state.d.qpos[i]), atol=1e-5)
    np.testing.assert_allclose(np.asarray(single.state.planner.x_des[0]),
                               np.asarray(batched.state.planner.x_des[i]), atol=1e-6)
    m1 = rollout.metrics(cfg, single)
    for k in ("ed", "f_avg", "dx_max"):
      np.testing.assert_allclose(m1[k][0], met[k][i], rtol=1e-4, atol=1e-6)
  assert len(set(np.round(met["ed"], 5))) == 3  # the instances really differ


# "switch" traces both planners' history writes in one program; "paper" alone is `slow`.
@pytest.mark.parametrize("variant", [pytest.param("paper", marks=pytest.mark.slow), "switch"])
def test_lockstep_history_slot_equals_per_instance_writes(variant):
  """``advance`` writes every instance's history at one shared slot; a plain scan of
  ``vmap(control_step)`` (each instance its own slot) gives the same trajectory, through
  bounces (a short stuck window) and after the buffer wraps."""
  # Headed into the side wall (as the force test below): stuck, Bouncing, back.
  instances = [instances_lib.Instance("l_corner", heading=-90.0 + 8.0 * i, seed=i)
               for i in range(3)]
  cfg, worlds, keys = _setup("peg", instances, duration=2.5)
  cfg = dataclasses.replace(cfg, planner=variant)
  p = params.stack([params.make("self-tuning", h=120.0, m=300.0, noise_std=0.1,
                                              variant=float(i % 2)) for i in range(3)])
  m = scene.put_model(cfg.scene)
  n = cfg.n_steps
  s0 = jax.jit(lambda w, k: rollout.init_batch(cfg, m, w, k))(worlds, keys)
  # A 700-slot history: it wraps three times in 2.5 s.
  small = s0.replace(planner=s0.planner.replace(history=s0.planner.history[:, :700]))
  shared = jax.jit(lambda s: rollout.advance(cfg, m, worlds, p, s, n).state)(small)
  step = jax.vmap(lambda w, pp, s: rollout.control_step(cfg, m, w, pp, s)[0])
  own = jax.jit(lambda s: jax.lax.scan(lambda c, _: (step(worlds, p, c), None), s, None,
                                       length=n)[0])(small)
  np.testing.assert_allclose(np.asarray(shared.planner.history),
                             np.asarray(own.planner.history), atol=1e-6)
  np.testing.assert_allclose(np.asarray(shared.d.qpos), np.asarray(own.d.qpos), atol=1e-6)
  np.testing.assert_array_equal(np.asarray(shared.planner.n_bounces),
                                np.asarray(own.planner.n_bounces))
  assert int(np.max(np.asarray(own.planner.n_bounces))) > 0  # the FSM really switched


def test_peg_reaches_the_exit_of_a_straight_channel_at_v_explore(tmp_path):
  """Free-space tracking: CT equals the optimal time (length / v_constE) within 10 %."""
  path = tmp_path / "straight.toml"
  path.write_text('name = "straight"\ndescription = ""\nchannel_width = 0.045\n'
                  'wall_thickness = 0.01\nwall_height = 0.04\norigin = [0.5, -0.15]\n'
                  'heading = 90.0\nsegments = [{ line = 0.3 }]\n')
  instances = [instances_lib.Instance(str(path))]
  cfg, worlds, keys = _setup("peg", instances, duration=12.0)
  g = catalog.geometry(str(path))
  met, _ = runner_lib.Runner(cfg).run(worlds, params.make("self-tuning"), keys)
  assert met["outcome"][0] == metrics.SUCCESS
  assert met["ct"][0] == pytest.approx(g.length / 0.04, rel=0.1)


def test_panda_force_estimate_from_joint_torques_matches_contact_force():
  """Pushing the peg into the side wall: pinv(J^T) tau_ext equals the true contact force."""
  instances = [instances_lib.Instance("l_corner", heading=-90.0)]  # heading straight into a wall
  cfg, worlds, keys = _setup("panda", instances, duration=1.6, trace_every=20)
  p = params.make("high", noise_std=0.0, filter_hz=200.0, h=4000.0)
  m = scene.put_model(cfg.scene)
  res = jax.jit(lambda w, k: rollout.rollout(cfg, m, w, p, k))(worlds, keys)
  f_est = np.asarray(res.trace.f_est)[:, 0]
  f_true = np.asarray(res.trace.f_true)[:, 0]
  contact = np.linalg.norm(f_true, axis=-1) > 3.0
  assert contact.sum() > 10, "the peg never pressed on the wall"
  np.testing.assert_allclose(f_est[contact], f_true[contact], atol=1.0)
  # The arm held the peg vertical and the commanded torques obeyed the limits.
  rot = np.asarray(res.state.d.site_xmat[0, scene.ids(cfg.scene).tcp_site]).reshape(3, 3)
  assert rot[2, 2] < -0.99
  ctrl = np.asarray(res.state.d.ctrl[0])
  assert np.all(np.abs(ctrl) <= np.array(robot.TAU_MAX) + 1e-6)


def test_null_space_torque_numpy_oracle():
  """tau_st = (I - J^T J#^T) t with J# the damped pseudo-inverse, formed explicitly in
  NumPy; with little damping it moves no task coordinate (J tau_st ~ 0)."""
  rng = np.random.default_rng(0)
  for _ in range(10):
    u, _, vt = np.linalg.svd(rng.normal(size=(6, 7)))
    jac = u @ np.diag(rng.uniform(0.3, 2.0, size=6)) @ vt[:6]  # a Panda-like conditioning
    q, qd, q_null = rng.normal(size=7), rng.normal(size=7), rng.normal(size=7)
    lam, k = 1e-2, 5.0
    pinv = jac.T @ np.linalg.inv(jac @ jac.T + lam**2 * np.eye(6))
    want = (np.eye(7) - jac.T @ pinv.T) @ (k * (q_null - q) - 2.0 * np.sqrt(k) * qd)
    jac32 = jnp.asarray(jac, jnp.float32)
    tcp = kinematics.TcpState(x=jnp.zeros(3), v=jnp.zeros(3), rot=jnp.eye(3), omega=jnp.zeros(3),
                              jac=jac32, gram=kinematics.damped_gram(jac32, lam))
    got = np.asarray(controller.null_space_torque(
        tcp, *(jnp.asarray(a, jnp.float32) for a in (q, qd, q_null)), k))
    np.testing.assert_allclose(got, want, rtol=2e-4, atol=2e-4)
    posture = k * (q_null - q) - 2.0 * np.sqrt(k) * qd
    assert np.linalg.norm(jac @ got) < 2e-3 * np.linalg.norm(jac @ posture)


def test_torque_limits_numpy_oracle():
  spec = robot.panda()
  rng = np.random.default_rng(0)
  tau_prev = rng.uniform(-10, 10, 7)
  tau = rng.uniform(-200, 200, 7)
  got = np.asarray(controller.limit_torque(spec, jnp.asarray(tau), jnp.asarray(tau_prev), 0.001))
  want = np.clip(tau_prev + np.clip(tau - tau_prev, -1.0, 1.0), -np.array(robot.TAU_MAX),
                 np.array(robot.TAU_MAX))
  np.testing.assert_allclose(got, want, atol=1e-5)


def test_metrics_accumulate_until_the_outcome():
  acc = metrics.init(jnp.zeros(3))
  x = jnp.array([0.0, 0.0])
  for i in range(4):
    acc = metrics.update(acc, x + 0.01 * (i + 1), x, jnp.array([3.0, 4.0]), jnp.array([0.0, 1.0]),
                         jnp.int32(planner.BOUNCE if i == 1 else planner.EXPLORE),
                         jnp.bool_(i == 3), jnp.bool_(False), jnp.bool_(False))
  out = metrics.summarize(acc, jnp.int32(1), 0.001)
  assert out["outcome"] == metrics.SUCCESS and int(acc.steps) == 3
  assert out["f_avg"] == pytest.approx(5.0) and out["f_avg_true"] == pytest.approx(1.0)
  assert out["ed"] == pytest.approx(3 * 0.01 * np.sqrt(2), rel=1e-5)
  assert out["ct"] == pytest.approx(0.003)
  assert out["t_bounce"] == pytest.approx(0.001)
