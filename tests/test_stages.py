"""The control step's flat list of stages (loop/stages.py) and its static switches.

Oracles: each static switch (a term compiled out where every lane has it at its zero
default) against the general path at that default, on the same states (the switched-off
program must give the same trajectory); and the switch is live: with the field away from
its default the two paths differ, so the equality check can fail.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import params as params_lib
from mjx_explorer.control import energy as energy_lib
from mjx_explorer.loop import rollout
from mjx_explorer.loop import stages as stages_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.world import scene as scene_lib

STEPS = 60
NAMES = ("kinematics", "sensing", "delay", "metrics", "planning", "stiffness", "energy_tank",
         "torque_law", "limits", "joint_friction", "physics")


@pytest.fixture(scope="module")
def setup():
  insts = [instances_lib.Instance("l_corner", seed=1, lateral=0.002),
           instances_lib.Instance("l_corner", seed=2, heading=4.0)]
  scene = instances_lib.scene_for(insts, robot="peg")
  cfg = rollout.RolloutConfig(scene=scene, duration=1.0)
  m = scene_lib.put_model(scene)
  worlds = instances_lib.worlds(scene, insts)
  state = jax.jit(lambda m, w, k: rollout.init_batch(cfg, m, w, k))(
      m, worlds, instances_lib.keys(insts))
  return cfg, m, worlds, state


def _run(cfg, m, worlds, params, state):
  """STEPS control steps of the batch (vmap, lockstep slot), the final state."""
  @jax.jit
  def go(p, s):
    step = jax.vmap(lambda w, s, slot: rollout.control_step(cfg, m, w, p, s, slot)[0],
                    in_axes=(0, 0, None))

    def one(s, _):
      return step(worlds, s, s.planner.count[0] % s.planner.history.shape[1]), None
    return jax.lax.scan(one, s, None, length=STEPS)[0]
  return go(params, state)


def _leaves(state):
  keep = (state.d.qpos, state.d.qvel, state.d.ctrl, state.f_filt, state.planner.x_des,
          state.acc.f_est_sum, state.acc.path, state.energy.tank, state.acc.energy.injected)
  return [np.asarray(x) for x in keep]


def test_the_step_is_the_flat_list_of_named_stages(setup):
  cfg, m, worlds, state = setup
  assert stages_lib.DEFAULT.names == NAMES
  p = params_lib.make("self-tuning")
  one = jax.tree_util.tree_map(lambda x: x[0], state)
  w0 = jax.tree_util.tree_map(lambda x: x[0], worlds)
  jaxpr = jax.make_jaxpr(lambda s: rollout.control_step(cfg, m, w0, p, s))(one)
  scopes = set()
  for eqn in jaxpr.jaxpr.eqns:
    stack = str(eqn.source_info.name_stack)
    if stack:
      scopes.add(stack.split("/")[0])
  # every stage that computes something at the defaults shows up under its own scope
  assert set(NAMES) - {"delay", "joint_friction"} <= scopes, scopes
  assert scopes <= set(NAMES), scopes - set(NAMES)


def test_swap_replaces_one_stage_and_refuses_unknown_names():
  swapped = stages_lib.DEFAULT.swap(sensing=lambda s, inp: s)
  assert swapped.names == NAMES and swapped.sequence[1].fn is not stages_lib.sensing
  assert swapped.sequence[0] == stages_lib.DEFAULT.sequence[0]
  with pytest.raises(ValueError, match="unknown stages"):
    stages_lib.DEFAULT.swap(sense=lambda s, inp: s)
  with pytest.raises(ValueError, match="unknown terms"):
    stages_lib.Stages(unused=frozenset({"friction"}))


def test_unused_terms_reads_a_concrete_batch_and_never_a_traced_one():
  p = params_lib.make("self-tuning")
  assert stages_lib.unused_terms(p) == {"joint_friction", "latency", "bias", "tank",
                                        "instance_lags"}
  mixed = jax.tree_util.tree_map(lambda *x: jnp.stack(x), p,
                                 p.replace(latency=jnp.float32(0.4), bias_y=jnp.float32(0.5),
                                           tank=jnp.float32(1.0)))
  # 0.4 rounds to 0; h and m are the same in both lanes
  assert stages_lib.unused_terms(mixed) == {"joint_friction", "latency", "instance_lags"}
  for field in ("h", "m"):
    lanes = jax.tree_util.tree_map(lambda *x: jnp.stack(x), p,
                                   p.replace(**{field: getattr(p, field) + 1.0}))
    assert "instance_lags" not in stages_lib.unused_terms(lanes)
  seen = []
  jax.jit(lambda q: seen.append(stages_lib.unused_terms(q)) or q.k_max)(p)
  assert seen == [frozenset()]


def test_the_runner_keeps_a_term_on_once_a_batch_used_it():
  cfg = rollout.RolloutConfig(scene=scene_lib.SceneConfig(robot="peg"), duration=0.1)
  r = runner_lib.Runner(cfg)
  p = params_lib.make("self-tuning")
  lags = {"instance_lags"}
  assert r.config_for(p).stages.unused == {"joint_friction", "latency", "bias", "tank"} | lags
  assert r.config_for(p.replace(latency=jnp.float32(3.0))).stages.unused == {
      "joint_friction", "bias", "tank"} | lags
  assert r.config_for(p).stages.unused == {"joint_friction", "bias", "tank"} | lags  # sticky
  two = jax.tree_util.tree_map(lambda *x: jnp.stack(x), p, p.replace(h=jnp.float32(300.0)))
  assert "instance_lags" not in r.config_for(two).stages.unused
  assert "instance_lags" not in r.config_for(p).stages.unused  # sticky
  own = runner_lib.Runner(dataclasses.replace(cfg, stages=stages_lib.DEFAULT.without("ledger")))
  assert "ledger" in own.config_for(p.replace(tank=jnp.float32(1.0))).stages.unused


@pytest.mark.parametrize("term,value", [("joint_friction", 0.8), ("latency", 4.0),
                                        ("bias", 2.0), ("tank", 1.0)])
def test_a_switched_off_term_equals_the_general_path_at_its_default(setup, term, value):
  cfg, m, worlds, state = setup
  off = dataclasses.replace(cfg, stages=stages_lib.DEFAULT.without(term))
  p0 = params_lib.make("self-tuning")
  field = {"bias": "bias_x"}.get(term, term)
  # a small tank that limits often, so the live check below sees the limit act
  p1 = p0.replace(**{field: jnp.float32(value)}, tank_init=jnp.float32(1e-4),
                  tank_min=jnp.float32(0.0), tank_max=jnp.float32(1e-4))
  general0, off0 = _leaves(_run(cfg, m, worlds, p0, state)), _leaves(_run(off, m, worlds, p0, state))
  for a, b in zip(general0, off0):
    np.testing.assert_allclose(b, a, rtol=1e-6, atol=1e-9)
  if term == "tank":  # straight free motion never asks the tank: live check on one step
    return
  # live: away from the default the switched-off program ignores the field
  general1, off1 = _leaves(_run(cfg, m, worlds, p1, state)), _leaves(_run(off, m, worlds, p1, state))
  assert max(float(np.max(np.abs(a - b))) for a, b in zip(general1, off1)) > 1e-7


def test_the_tank_switch_equals_the_traced_switch_at_0_and_ignores_it_at_1():
  k_prev, k_new = 300.0 * jnp.eye(3), jnp.diag(jnp.array([1000.0, 300.0, 300.0]))
  state = energy_lib.init().replace(k=k_prev, tank=jnp.float32(1e-3))
  e = jnp.array([0.01, 0.0, 0.0])
  args = (k_new, 40.0 * jnp.eye(3), e, jnp.zeros(3), jnp.zeros(3), jnp.zeros(3), jnp.zeros(3),
          0.001, jnp.bool_(False))
  for tank, same in ((0.0, True), (1.0, False)):
    p = params_lib.make("self-tuning", tank=tank)
    k_on, _, led_on = energy_lib.step(state, p, *args)
    k_off, _, led_off = energy_lib.step(state, p, *args, tank=False)
    assert bool(jnp.array_equal(k_on, k_off)) == same
    assert bool(jnp.array_equal(led_on.tank, led_off.tank)) == same
    assert not bool(led_off.limited)


def test_without_the_ledger_and_tank_the_trajectory_is_the_same_and_the_sums_stay_empty(setup):
  cfg, m, worlds, state = setup
  off = dataclasses.replace(cfg, stages=stages_lib.DEFAULT.without("ledger", "tank"))
  p = params_lib.make("self-tuning")
  general, bare = _run(cfg, m, worlds, p, state), _run(off, m, worlds, p, state)
  for a, b in zip(_leaves(general)[:7], _leaves(bare)[:7]):
    np.testing.assert_allclose(b, a, rtol=1e-6, atol=1e-9)
  assert float(np.max(np.asarray(general.acc.energy.dissipated))) > 0.0
  assert float(np.max(np.abs(np.asarray(bare.acc.energy.dissipated)))) == 0.0
