"""The CPU fix: importing mjx_explorer puts --xla_cpu_use_fusion_emitters=false in force."""

import os
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import pytest
from mujoco import mjx

from mjx_explorer import xla_flags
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
  assert out.stdout.split() == ["--xla_dump_to=/tmp/nowhere", xla_flags.FLAG]


def test_gpu_runs_left_alone():
  out = _run("import os, mjx_explorer; print(repr(os.environ.get('XLA_FLAGS')))",
             JAX_PLATFORMS="cuda")
  assert out.returncode == 0, out.stderr
  assert out.stdout.strip() == "None"


def test_flag_in_force_in_this_process():
  assert xla_flags.FLAG in os.environ.get("XLA_FLAGS", "").split()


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


_ROUNDING = """
import jax, jax.numpy as jnp, numpy as np
x = jnp.asarray(np.random.default_rng(0).standard_normal(1100).astype(np.float32))
print(np.asarray(jax.jit(lambda x: jnp.dot(x[:1000].reshape(10, 100), x[1000:]))(x)).tobytes().hex())
"""


def test_instruction_set_decides_the_rounding():
  """The cause of issue 26's cross-machine failure, shown on one host: the same jitted
  float32 program under two ISA caps gives other bits (FMA and the vector width change the
  order of the sums), and under one cap it is repeatable. Hence the suite's pin
  (conftest.ORACLE_ISA) and the tolerance path of tests/oracle_compare.py."""
  if xla_flags.host_isa() not in ("AVX2",) + xla_flags.ISA_LEVELS[3:]:
    pytest.skip("host below AVX2: the AVX2 cap cannot be reached")
  out = {isa: _run(_ROUNDING, XLA_FLAGS=f"{xla_flags.ISA_FLAG}={isa}", JAX_PLATFORMS="cpu")
         for isa in ("SSE4_2", "AVX2")}
  again = _run(_ROUNDING, XLA_FLAGS=f"{xla_flags.ISA_FLAG}=AVX2", JAX_PLATFORMS="cpu")
  assert all(o.returncode == 0 for o in (*out.values(), again)), [o.stderr for o in out.values()]
  assert out["SSE4_2"].stdout != out["AVX2"].stdout
  assert again.stdout == out["AVX2"].stdout


def test_isa_helpers():
  assert xla_flags.max_isa("--a --xla_cpu_max_isa=avx --xla_cpu_max_isa=AVX2") == "AVX2"
  assert xla_flags.max_isa("--a") is None
  info = "processor: 0\nflags\t\t: fpu sse4_2 avx avx2 fma\n"
  assert xla_flags.host_isa(info) == "AVX2"
  assert xla_flags.host_isa("flags : sse4_2 avx avx2\n") == "AVX"  # AVX2 needs FMA too
  assert xla_flags.host_isa("no flags line") is None
  with pytest.raises(ValueError, match="xla_cpu_max_isa"):
    xla_flags.pin_isa("AVX3")
