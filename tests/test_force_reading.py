"""F_avg's readings (docs/FIDELITY.md, H2): the paper's planar average of the sensed force
(``f_avg``, frozen) against the norm of the full 3-D estimate (``f_avg_3d``, a ledger row).

The 3-D reading counts the floor's normal force, which the planar one never sees: on the
floating peg pressed 5 mm into the floor by k_z = 1000 N/m, ``f_avg_3d`` carries the ~5 N
the planar average leaves out; held clear of the floor the two readings agree.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import peg_batch
from mjx_explorer import params as params_lib
from mjx_explorer.loop import metrics
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.planning import modes
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import results


def _acc(f3, n=3, **kw):
  acc = metrics.init(jnp.zeros(3))
  for i in range(n):
    acc = metrics.update(acc, jnp.array([0.01 * (i + 1), 0.0]), jnp.zeros(2), f3[:2],
                         jnp.zeros(2), jnp.int32(modes.EXPLORE), jnp.bool_(False),
                         jnp.bool_(False), jnp.bool_(False), **kw)
  return metrics.summarize(acc, jnp.int32(0), 0.001)


def test_the_3d_reading_counts_the_normal_component_the_planar_one_drops():
  f3 = jnp.array([3.0, 4.0, 12.0])
  out = _acc(f3, f_est3=f3)
  assert out["f_avg"] == pytest.approx(5.0) and out["f_avg_3d"] == pytest.approx(13.0)
  planar_only = _acc(f3)  # without the 3-D estimate the reading falls back to the planar one
  assert planar_only["f_avg_3d"] == pytest.approx(5.0)
  assert "f_avg_3d" in results.metric_columns()


def test_pressed_into_the_floor_the_3d_reading_carries_the_normal_force():
  gaps = (0.002, -0.005)
  insts = [instances_lib.Instance("l_corner", seed=1, floor_gap=g) for g in gaps]
  cfg, m, worlds, keys = peg_batch.make(insts, duration=0.5)
  p = params_lib.as_arrays(params_lib.make("high"))
  res = jax.jit(rollout_lib.rollout, static_argnums=0)(cfg, m, worlds, p,
                                                        keys)
  out = rollout_lib.metrics(cfg, res)
  clear, pressed = 0, 1
  np.testing.assert_allclose(out["f_avg_3d"][clear], out["f_avg"][clear], rtol=1e-3, atol=0.05)
  k_z = float(p.k_min)
  extra = out["f_avg_3d"][pressed] - out["f_avg"][pressed]
  # the normal force k_z d (5 N) less what the planar part already holds (norm of the sum)
  assert 0.5 * k_z * 0.005 < extra <= k_z * 0.005 * 1.2, (out["f_avg"], out["f_avg_3d"])


def test_a_payload_error_sags_the_tcp_by_its_weight_over_k_z_and_the_estimate_sees_it():
  """Params.payload_error (the gravity-compensation error, FIDELITY.md H1): the floating peg
  held clear of any floor, the high profile (k_z = 1000 N/m): 0.3 kg of unmodelled payload
  sags the tcp by 0.3 G / k_z (2.9 mm) and puts -0.3 G (2.9 N) along z into the estimate,
  which the 3-D F_avg counts and the planar one does not."""
  insts = [instances_lib.Instance("l_corner", seed=1), instances_lib.Instance("l_corner", seed=1)]
  cfg, m, worlds, keys = peg_batch.make(insts, duration=0.6)
  p = params_lib.make("high")
  batch = jax.tree_util.tree_map(lambda *x: jnp.stack([jnp.asarray(v, jnp.float32) for v in x]),
                                 p, p.replace(payload_error=0.3))
  run = jax.jit(rollout_lib.rollout, static_argnums=0)
  res = run(cfg, m, worlds, batch, keys)
  z = np.asarray(res.state.d.qpos[:, 2])
  weight = 0.3 * params_lib.G
  assert z[0] - z[1] == pytest.approx(weight / float(p.k_min), rel=0.1)
  out = rollout_lib.metrics(cfg, res)
  assert out["f_avg_3d"][1] - out["f_avg_3d"][0] == pytest.approx(weight, rel=0.15)
  assert abs(out["f_avg"][1] - out["f_avg"][0]) < 0.3


def test_the_contact_time_reading_averages_only_the_steps_in_contact():
  """H14: ``f_avg_contact`` is the planar estimate's mean over the steps whose true planar
  contact force exceeds ``metrics.CONTACT_N``; ``contact_share`` their fraction. Four steps,
  estimates 1, 2, 3, 4 N, in contact at the second and the fourth (true 0.2, 3, 0.4, 6 N)."""
  acc = metrics.init(jnp.zeros(3))
  for i, (fe, ft) in enumerate(((1.0, 0.2), (2.0, 3.0), (3.0, 0.4), (4.0, 6.0))):
    acc = metrics.update(acc, jnp.array([0.01 * (i + 1), 0.0]), jnp.zeros(2),
                         jnp.array([fe, 0.0]), jnp.array([0.0, ft]), jnp.int32(modes.EXPLORE),
                         jnp.bool_(False), jnp.bool_(False), jnp.bool_(False))
  out = metrics.summarize(acc, jnp.int32(0), 0.001)
  assert out["f_avg"] == pytest.approx(2.5)  # the paper's reading: every step
  assert out["f_avg_contact"] == pytest.approx(3.0)  # (2 + 4) / 2
  assert out["contact_share"] == pytest.approx(0.5)
  assert {"f_avg_contact", "contact_share"} <= set(results.metric_columns())
  never = metrics.summarize(metrics.init(jnp.zeros(3)), jnp.int32(0), 0.001)
  assert never["f_avg_contact"] == 0.0 and never["contact_share"] == 0.0
