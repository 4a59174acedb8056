"""The soft logic of the planner (the former relaxed planner): equal to the exact logic at low
temperature for every reading, on toy contacts (no MJX) and on a short MJX rollout; soft
metrics equal to the hard ones; threshold gradients against finite differences."""

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import params as params_lib
from mjx_explorer.loop import metrics
from mjx_explorer.loop import rollout
from mjx_explorer.planning import fsm, select, state as st
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import scene

# One xdist worker runs this module: its module-scoped fixture is built once (README).
pytestmark = pytest.mark.xdist_group(__name__)

DT = 0.001
P = params_lib.make("self-tuning")
COLD = 1e-5

# name: (free region lo, hi (m), heading, Params overrides, walls_until, expected modes)
SCENES = {
    # A corner (x <= 20 mm, y >= -5 mm); the walls vanish at 3 s (a released contact).
    "corner": ([-1.0, -0.005], [0.02, 1.0], [1.0, -0.3], {}, 3000,
               [fsm.EXPLORE, fsm.BOUNCE, fsm.EXPLORE]),
    "abort": ([-1.0, -0.005], [0.02, 1.0], [1.0, -0.3], {"f_abort": 15.0}, None,
              [fsm.EXPLORE, fsm.ERROR]),
    # A tube (|y| <= 2 mm) ending at x = 30 mm, entered head-on: the trend of m > h steps is
    # along the tube, so (alpha, beta) = 0 and the robot stays pressed in Bouncing until a
    # reading renews the direction; the readings part here.
    # (f_low and R_th off the toy's round numbers: no force or distance within T s of a
    # threshold, where a gate would open halfway for a step.)
    "tube": ([-0.01, -0.002], [0.03, 0.002], [1.0, 0.0],
             {"h": 50.0, "m": 300.0, "f_low": 5.0123, "r_th": 0.00097}, None, None),
}


def _toy(state, params, n, lo, hi, walls_until=None):
  """A quasi-static planar contact: the robot follows x_d with a lag, clipped to the free
  region [lo, hi]; F = K (x - x_d), K = 1000 N/m. The walls vanish at step ``walls_until``.
  Returns per-step (mode, x_d, |F|, n_bounces)."""
  def body(carry, t):
    s, x = carry
    x_free = x + 0.2 * (s.x_des - x)
    on = jnp.ones(()) if walls_until is None else (t < walls_until).astype(jnp.float32)
    x_t = jnp.where(on > 0, jnp.clip(x_free, jnp.array(lo), jnp.array(hi)), x_free)
    f = 1000.0 * (x_t - s.x_des) * on
    s = fsm.step(s, x_t, f, params, DT)
    return (s, x_t), (s.mode, s.x_des, jnp.sqrt(jnp.sum(f * f) + 1e-12), s.n_bounces)
  _, out = jax.lax.scan(body, (state, jnp.zeros(2)), jnp.arange(n))
  return out


def _scene(name, reading, temperature=None, n=4500):
  lo, hi, heading, overrides, walls_until, _ = SCENES[name]
  p = P.replace(reading=jnp.float32(reading),
                **{k: jnp.float32(v) for k, v in overrides.items()})
  s = st.init(jnp.zeros(2), jnp.array(heading), temperature=temperature, reading=reading)
  return jax.jit(lambda s: _toy(s, p, n, lo, hi, walls_until))(s)


def _transitions(modes):
  modes = np.asarray(modes)
  return [int(modes[0])] + [int(m) for m in modes[1:][np.diff(modes) != 0]]


@pytest.mark.parametrize("name, reading", [("corner", 0), ("abort", 0), ("corner", 1),
                                           ("tube", 0), ("tube", 1), ("tube", 2)])
def test_soft_planner_equals_exact_planner_at_low_temperature(name, reading):
  """Same closed loop, exact and soft (T = 1e-5, the same reading): same mode at every
  step, same number of bounces, the same x_d."""
  mode_e, x_e, _, nb_e = _scene(name, reading)
  mode_s, x_s, _, nb_s = _scene(name, reading, COLD)
  expected = SCENES[name][-1]
  if expected is not None:
    assert _transitions(mode_e) == expected  # the scenario visits the modes it should
  np.testing.assert_array_equal(np.asarray(mode_s), np.asarray(mode_e))
  np.testing.assert_allclose(np.asarray(x_s), np.asarray(x_e), atol=1e-6)
  np.testing.assert_allclose(np.asarray(nb_s), np.asarray(nb_e), atol=1e-4)


def test_the_readings_part_on_the_tube():
  """The tube scenario tells the three readings apart (so the test above compares them)."""
  bounces = [float(_scene("tube", r)[3][-1]) for r in (0, 1, 2)]
  assert len(set(bounces)) == 3, bounces


def test_mode_weights_stay_a_distribution_at_a_working_temperature():
  for reading in (0, 1, 2):
    s = st.init(jnp.zeros(2), jnp.array([1.0, -0.3]), temperature=0.5, reading=reading)
    p = P.replace(reading=jnp.float32(reading))
    final = jax.jit(lambda s: jax.lax.fori_loop(0, 2500, lambda i, s: fsm.step(
        s, s.x_des - jnp.array([0.0, 0.003]), jnp.array([0.0, 6.0]), p, DT), s))(s)
    w = np.asarray(final.soft.weights)
    assert np.all(w >= 0) and abs(float(w.sum()) - 1.0) < 1e-5
    assert 0.0 < float(final.n_bounces) and np.all(np.isfinite(np.asarray(final.x_des)))


def test_soft_metrics_equal_hard_metrics_at_low_temperature():
  """A hand-made pass through an exit: soft CT, F_avg, ED, success = the exact ones."""
  world = types.SimpleNamespace(exit=jnp.array([0.1, 0.0]), exit_dir=jnp.array([1.0, 0.0]),
                                exit_halfwidth=jnp.float32(0.0225))
  xs = np.stack([np.linspace(0.0, 0.12, 300), 0.002 * np.sin(np.arange(300) / 7.0)], 1)
  fs = np.stack([3.0 + np.cos(np.arange(300) / 5.0), np.zeros(300)], 1)
  hard, soft = metrics.init(jnp.zeros(3)), metrics.soft_init(jnp.zeros(2))
  for x, f in zip(jnp.asarray(xs, jnp.float32), jnp.asarray(fs, jnp.float32)):
    past = metrics.past_exit(world, x)
    assert bool(past) == bool(x[0] > 0.1)
    hard = metrics.update(hard, x, x, f, f, jnp.int32(0), past, jnp.bool_(False),
                          jnp.bool_(False))
    soft = metrics.soft_update(soft, world, x, f, P, COLD)
  h = metrics.summarize(hard, 0, DT)
  o = {k: float(v) for k, v in metrics.objective_metrics(hard, DT, 1.0).items()}
  s = {k: float(v) for k, v in metrics.soft_summary(soft, DT).items()}
  assert h["success"] and o["success"] == 1.0 and s["success"] == pytest.approx(1.0, abs=1e-4)
  assert s["ct"] == pytest.approx(float(h["ct"]), abs=DT) and o["ct"] == float(h["ct"])
  assert s["f_avg"] == pytest.approx(float(h["f_avg"]), rel=1e-3)
  assert s["ed"] == pytest.approx(float(h["ed"]), rel=1e-3)


def test_soft_threshold_gradients_match_finite_differences_on_the_toy_contact():
  """d mean|F| / d(f_low, f_high) through the soft planner on a sliding toy contact."""
  s0 = st.init(jnp.zeros(2), jnp.array([1.0, -0.3]), temperature=0.5)

  def mean_force(th):
    p = P.replace(f_low=th[0], f_high=th[1])
    return jnp.mean(_toy(s0, p, 1300, [-1.0, -0.005], [0.5, 1.0])[2])
  th = jnp.array([5.0, 7.0])
  grad = np.asarray(jax.jit(jax.grad(mean_force))(th))
  f = jax.jit(mean_force)
  h = 0.05
  fd = np.array([(float(f(th.at[i].add(h))) - float(f(th.at[i].add(-h)))) / (2 * h)
                 for i in range(2)])
  assert np.all(np.abs(fd) > 1e-3)  # both thresholds matter here
  np.testing.assert_allclose(grad, fd, rtol=0.05)


# ------------------------------------------------------------------ a short MJX rollout


@pytest.fixture(scope="module")
def wall_push():
  """The peg headed into the side wall of the L corner (stuck, Bouncing, back), 0.5 s, a
  short stuck window; the exact logic for readings 0, 1, 2 in one batch."""
  instances = [instances_lib.Instance("l_corner", heading=-90.0, seed=1)] * 3
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for(instances, robot="peg"),
                              duration=0.5, trace_every=1, block=250)
  m = scene.put_model(cfg.scene)
  worlds, keys = instances_lib.worlds(cfg.scene, instances), instances_lib.keys(instances)
  p = params_lib.stack([params_lib.make("self-tuning", h=60.0, m=300.0,
                                                  noise_std=0.1, reading=float(r))
                                  for r in range(3)])
  run = jax.jit(lambda s: rollout.advance(cfg, m, worlds, p, s, cfg.n_steps).trace)
  exact = run(rollout.init_batch(cfg, m, worlds, keys))
  return types.SimpleNamespace(cfg=cfg, m=m, worlds=worlds, keys=keys, run=run, exact=exact)


@pytest.mark.parametrize("reading", [0, 1, 2])
def test_soft_rollout_equals_exact_rollout_at_low_temperature(wall_push, reading):
  """MJX closed loop, soft (T = 1e-5, static reading) against exact (Params.reading): the
  same mode at every step, x_d within 0.1 mm."""
  w = wall_push
  s = rollout.init_batch(w.cfg, w.m, w.worlds, w.keys)
  soft = jax.vmap(lambda wd: select.init_for("paper", wd.x0[:2], wd.heading, COLD, reading))
  soft = w.run(s.replace(planner=soft(w.worlds)))
  mode_e, mode_s = np.asarray(w.exact.mode)[:, reading], np.asarray(soft.mode)[:, reading]
  assert fsm.BOUNCE in _transitions(mode_e)  # it bounced
  np.testing.assert_array_equal(mode_s, mode_e)
  np.testing.assert_allclose(np.asarray(soft.x_des)[:, reading],
                             np.asarray(w.exact.x_des)[:, reading], atol=1e-4)
