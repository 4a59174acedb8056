"""The planner's history reads in a lockstep batch (``stages.Lockstep``, issue 27 item 1).

Oracles: the planner step of a batch on its shared count and lags (one index for the batch,
as ``rollout.advance`` runs it) against the same step with each instance's own count and
lags (a per-instance gather), bit for bit, on random histories, counts and lags, for every
planner, the soft logic and the 3-D planner; the same through ``rollout.advance`` with the
``instance_lags`` switch on a batched Params; and XLA's bytes of the compiled planner step:
the lockstep program below a bound, the per-instance one above it (so the bound can fail).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import params as params_lib
from mjx_explorer.loop import rollout
from mjx_explorer.loop import stages as stages_lib
from mjx_explorer.planning import select
from mjx_explorer.study import bench_measure
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import scene as scene_lib


B = 8
DT = 0.001


def _batch(planner, dim, length, count, seed, temperature=None):
  """B planner states with a random history of ``length + 1`` slots, all at ``count``."""
  rng = np.random.default_rng(seed)
  x0 = jnp.asarray(rng.normal(size=(B, dim)) * 0.01, jnp.float32)
  heading = jnp.asarray(rng.normal(size=(B, dim)), jnp.float32)
  s = jax.vmap(lambda x, h: select.init_for(planner, x, h, temperature, history_len=length))(
      x0, heading)
  hist = jnp.asarray(rng.normal(size=s.history.shape) * 0.01, jnp.float32)
  # some lanes already Bouncing, so both branches read their lags
  mode = jnp.asarray(rng.integers(0, 2, size=B), jnp.int32)
  s = s.replace(history=hist, count=jnp.full((B,), count, jnp.int32),
                in_mode=jnp.full((B,), count, s.in_mode.dtype), mode=mode)
  x = jnp.asarray(rng.normal(size=(B, dim)) * 0.01, jnp.float32)
  f = jnp.asarray(rng.normal(size=(B, dim)) * 6.0, jnp.float32)
  return s, x, f


def _params(h, m, variant=0.0):
  """A batched Params, one (h, m) for every lane; r_th large so that lanes get stuck."""
  p = params_lib.make("self-tuning", h=float(h), m=float(m), r_th=0.05, variant=variant)
  return jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (B,)), p)


def _own(planner, s, x, f, p):
  """Each lane's own count and lags: a per-instance index into its history."""
  slot = s.count[0] % s.history.shape[1]
  return jax.vmap(lambda s, x, f, p: select.plan_step(planner, s, x, f, p, DT, slot),
                  in_axes=(0, 0, 0, 0))(s, x, f, p)


def _shared(planner, s, x, f, p):
  """The lockstep path of ``stages.planning``: the batch's count, h and m outside vmap."""
  slot = s.count[0] % s.history.shape[1]
  ls = stages_lib.Lockstep(count=s.count[0], h=p.h[0], m=p.m[0])
  return jax.vmap(lambda s, x, f, p: select.plan_step(planner, ls.planner(s), x, f,
                                                       ls.params(p), DT, slot))(s, x, f, p)


def _assert_same(a, b):
  la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
  assert len(la) == len(lb)
  for u, v in zip(la, lb):
    np.testing.assert_array_equal(np.asarray(u), np.asarray(v))


CASES = [("paper", 2, None), ("robust", 2, None), ("switch", 2, None), ("paper", 2, 0.05),
         ("paper", 3, None)]


@pytest.mark.parametrize("planner,dim,temperature", CASES)
def test_the_shared_index_reads_what_each_instance_reads(planner, dim, temperature):
  length = 40
  own, shared = jax.jit(_own, static_argnums=0), jax.jit(_shared, static_argnums=0)
  # counts before the lags exist (the oldest slot), at the wrap and well past it; lags 1,
  # inside the buffer, at its end, beyond it (clamped)
  for i, (count, h, m) in enumerate([(0, 5, 9), (3, 5, 9), (7, 40, 2), (41, 13, 40),
                                     (123, 1, 60), (77, 31, 17)]):
    s, x, f = _batch(planner, dim, length, count, seed=i, temperature=temperature)
    p = _params(h, m, variant=0.0 if planner != "switch" else 1.0)
    if planner == "switch":  # lanes split between the two planners
      p = p.replace(variant=jnp.asarray(np.arange(B) % 2, jnp.float32))
    a, b = own(planner, s, x, f, p), shared(planner, s, x, f, p)
    _assert_same(a, b)
  # the reads matter: another lag gives another step (the check above can fail)
  c = shared(planner, s, x, f, _params(h + 7, m + 11))
  assert any(not np.array_equal(np.asarray(u), np.asarray(v)) for u, v in
             zip(jax.tree_util.tree_leaves(b), jax.tree_util.tree_leaves(c)))


def _kb(fn, planner, s, x, f, p):
  c = jax.jit(fn, static_argnums=0, donate_argnums=1).lower(planner, s, x, f, p).compile()
  return bench_measure.xla_cost(c)["bytes accessed"] / B / 1e3, c.as_text()


@pytest.mark.parametrize("planner", ["paper", "robust"])
def test_the_lockstep_planner_step_reads_no_whole_history(planner):
  """XLA's bytes per instance of the planner step at the full history (MAX_HISTORY): the
  per-instance reads are gathers charged the whole (4001, 2) buffer each (32 KB); the
  shared index is a dynamic slice. Measured (jax 0.10.2, CPU, batch 8): paper 65.0 -> 1.1 KB,
  robust 99.9 -> 3.6 KB (its other per-instance gathers index (3, 2) and (4, 2) candidates)."""
  s, x, f = _batch(planner, 2, params_lib.MAX_HISTORY, 2500, seed=0)
  p = _params(500, 2000)
  own_kb, own_hlo = _kb(_own, planner, s, x, f, p)
  s, x, f = _batch(planner, 2, params_lib.MAX_HISTORY, 2500, seed=0)
  shared_kb, shared_hlo = _kb(_shared, planner, s, x, f, p)
  assert own_kb > 30.0 and " gather(" in own_hlo, own_kb  # the cost the bound below removes
  assert shared_kb < 5.0, shared_kb  # one history gather alone would be 32 KB
  assert "f64[" not in shared_hlo


@pytest.mark.slow  # ~40 s; the step-level bit identity (test_the_shared_index_reads_what_each_
# instance_reads) and the text-identical regression oracles cover it in the default run
def test_advance_with_one_lag_for_the_batch_equals_the_per_instance_lags():
  """``rollout.advance`` on a batched Params with one h and m: the ``instance_lags`` switch
  (``for_batch``) reads at the batch's index, the general path at each lane's; the same
  trajectory bit for bit, through bounces."""
  insts = [instances_lib.Instance("l_corner", heading=-90.0 + 8.0 * i, seed=i) for i in range(2)]
  scene = instances_lib.scene_for(insts, robot="peg")
  cfg = rollout.RolloutConfig(scene=scene, duration=0.4, block=100)
  m = scene_lib.put_model(scene)
  worlds = instances_lib.worlds(scene, insts)
  p = params_lib.stack([params_lib.make("self-tuning", h=40.0, m=100.0,
                                                  noise_std=0.1) for _ in insts])
  lean = rollout.for_batch(cfg, p)
  assert "instance_lags" in lean.stages.unused
  general = dataclasses.replace(lean, stages=dataclasses.replace(
      lean.stages, unused=lean.stages.unused - {"instance_lags"}))
  s0 = jax.jit(lambda w, k: rollout.init_batch(cfg, m, w, k))(worlds, instances_lib.keys(insts))
  s0 = s0.replace(planner=s0.planner.replace(history=s0.planner.history[:, :200]))
  run = {c: jax.jit(lambda s, c=c: rollout.advance(c, m, worlds, p, s, c.n_steps).state)(s0)
         for c in (lean, general)}
  _assert_same(run[lean], run[general])
  assert int(np.max(np.asarray(run[lean].planner.n_bounces))) > 0  # the FSM really switched
