"""MuJoCo C beside MJX in ``scripts/benchmark.py``: ``mujoco.rollout`` on the same scene.

``sc`` is a ``benchmark.Scene``; ``insts`` the distinct instances its worlds were built from.
"""

from __future__ import annotations

import statistics
import time
from typing import Sequence

import jax
import mujoco
import numpy as np

from mjx_explorer.world import scene as scene_lib


def mujoco_c(sc, insts: Sequence, batch: int, steps: int, repeats: int,
             nthread: int) -> dict:
  """(c): MuJoCo C, ``mujoco.rollout`` on ``nthread`` threads, the same scene and batch.

  Open loop with each instance's constant gravity-compensation command (no controller: the
  cheapest thing C can do, so the comparison favours C); one C model per maze (the maze is
  compiled in), cycled over the batch like the MJX instances.
  """
  from mujoco import rollout as c_rollout  # noqa: PLC0415 (optional at import)
  worlds = [jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), sc.worlds)
            for i in range(len(insts))]
  models = [scene_lib.c_model(sc.scene, w) for w in worlds]
  for mc in models:
    mc.opt.timestep = sc.cfg.dt
  states, ctrls = [], []
  for mc, w in zip(models, worlds):
    d = mujoco.MjData(mc)
    d.qpos[:] = w.qpos0
    d.ctrl[:w.ctrl0.shape[0]] = w.ctrl0
    mujoco.mj_forward(mc, d)
    st = np.empty(mujoco.mj_stateSize(mc, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(mc, d, st, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    states.append(st)
    ctrls.append(d.ctrl.copy())
  idx = np.arange(batch) % len(models)
  model_b = [models[i] for i in idx]
  state_b = np.stack([states[i] for i in idx])
  ctrl_b = np.stack([ctrls[i] for i in idx])[:, None, :]
  datas = [mujoco.MjData(models[0]) for _ in range(nthread)]
  out_state = np.empty((batch, steps, state_b.shape[1]))
  def call():
    c_rollout.rollout(model_b, datas, state_b, ctrl_b, nstep=steps, state=out_state,
                      persistent_pool=True)
  call()  # warm-up (thread pool)
  times = []
  for _ in range(repeats):
    t0 = time.perf_counter()
    call()
    times.append(time.perf_counter() - t0)
  median = statistics.median(times)
  return {"batch": batch, "steps": steps, "nthread": nthread, "times_s": times,
          "env_steps_per_s": batch * steps / median}
