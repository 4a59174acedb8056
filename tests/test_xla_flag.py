"""The CPU fix: importing mjx_explorer puts --xla_cpu_use_fusion_emitters=false in force."""

import os
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import pytest
from mujoco import mjx

from mjx_explorer import _xla_flags
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import scene


def _run(code, **env):
  full = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_PLATFORMS")}
  full.update(env)
  return subprocess.run([sys.executable, "-c", code], env=full, capture_output=True, text=True,
                        timeout=120)


def test_flag_appended_to_existing_flags_on_cpu():
  out = _run("import os, mjx_explorer; print(os.environ['XLA_FLAGS'])",
             XLA_FLAGS="--xla_dump_to=/tmp/nowhere", JAX_PLATFORMS="cpu")
  assert out.returncode == 0, out.stderr
  assert out.stdout.split() == ["--xla_dump_to=/tmp/nowhere", _xla_flags.FLAG]


def test_gpu_runs_left_alone():
  out = _run("import os, mjx_explorer; print(repr(os.environ.get('XLA_FLAGS')))",
             JAX_PLATFORMS="cuda")
  assert out.returncode == 0, out.stderr
  assert out.stdout.strip() == "None"


def test_flag_in_force_in_this_process():
  assert _xla_flags.FLAG in os.environ.get("XLA_FLAGS", "").split()


def test_seven_dof_batched_step_stays_fast():
  """Without the flag a 7-link arm runs ~36 env-steps/s on this CPU (docs/FACTS.md); with it, >1k."""
  cfg = scene.SceneConfig(robot="panda", n_walls=8)
  worlds = instances_lib.worlds(cfg, [instances_lib.Instance("l_corner")] * 16)
  m = scene.put_model(cfg)

  @jax.jit
  def run(worlds):
    def one(world):
      m_i = scene.with_world(m, world)
      d = scene.init_data(m_i, world)
      return jax.lax.fori_loop(0, 100, lambda _, d: mjx.step(m_i, d), d).qpos
    return jax.vmap(one)(worlds)

  jax.block_until_ready(run(worlds))
  t0 = time.perf_counter()
  jax.block_until_ready(run(worlds))
  rate = 16 * 100 / (time.perf_counter() - t0)
  # 200: five times the flagless rate, with room for the suite's second worker on the core.
  assert rate > 200.0, f"{rate:.0f} env-steps/s: the CPU flag is not in force"
