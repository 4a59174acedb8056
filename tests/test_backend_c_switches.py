"""backend_c.Runner compiles out the terms at zero for the whole batch (``rollout.for_batch``,
as loop.runner does for MJX): the same metrics, trace and state as the general step, bit for
bit, but for the delay line that a switched-off latency leaves unwritten (never read)."""

import jax
import numpy as np
import pytest

from mjx_explorer import params
from mjx_explorer.loop import backend_c
from mjx_explorer.loop import rollout
from mjx_explorer.study import instances as instances_lib

pytestmark = pytest.mark.xdist_group(__name__)


def _same(a, b):
  a, b = np.asarray(a), np.asarray(b)
  return a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")


def test_switched_c_step_gives_the_general_steps_numbers(monkeypatch):
  instances = [instances_lib.Instance("l_corner", seed=3),
               instances_lib.Instance("l_corner", heading=-90.0, seed=4)]  # into the wall
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for(instances, robot="peg"),
                              duration=0.3, trace_every=10, block=100)
  worlds, keys = instances_lib.worlds(cfg.scene, instances), instances_lib.keys(instances)
  p = params.make("self-tuning", noise_std=0.2)

  switched = backend_c.Runner(cfg, segment=cfg.duration)
  met_s, tr_s = switched.run(worlds, p, keys)
  (unused,) = switched._steps  # noqa: SLF001
  assert {"latency", "bias", "joint_friction", "tank"} <= unused
  monkeypatch.setattr(rollout, "for_batch", lambda cfg, params: cfg)
  general = backend_c.Runner(cfg, segment=cfg.duration)
  met_g, tr_g = general.run(worlds, p, keys)
  assert general._steps.keys() == {frozenset()}  # noqa: SLF001

  assert set(met_s) == set(met_g) and all(_same(met_s[k], met_g[k]) for k in met_s)
  assert float(np.max(np.abs(np.asarray(tr_g.f_true)))) > 0.1  # in contact
  for a, b in zip(jax.tree_util.tree_leaves(tr_s), jax.tree_util.tree_leaves(tr_g)):
    assert _same(a, b)
  s, g = switched.last_state, general.last_state
  for a, b in zip(jax.tree_util.tree_leaves(s.replace(f_delay=None)),
                  jax.tree_util.tree_leaves(g.replace(f_delay=None))):
    assert _same(a, b)
  assert not np.any(np.asarray(s.f_delay))  # never written with latency switched off


def test_a_term_once_used_stays_on():
  """As loop.runner: after a batch with a delay, a batch without one reuses its step."""
  instances = [instances_lib.Instance("l_corner", seed=3)]
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for(instances, robot="peg"),
                              duration=0.05, block=50)
  worlds, keys = instances_lib.worlds(cfg.scene, instances), instances_lib.keys(instances)
  r = backend_c.Runner(cfg, segment=cfg.duration)
  r.run(worlds, params.make("self-tuning", latency=3.0), keys)
  r.run(worlds, params.make("self-tuning"), keys)
  (unused,) = r._steps  # noqa: SLF001
  assert "latency" not in unused and {"bias", "tank"} <= unused
  assert r.programs == 1
