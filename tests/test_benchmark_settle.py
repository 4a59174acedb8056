"""scripts/benchmark.py --settle: the timed steps start where a sweep's do, in contact
(issue 27: a contact-free benchmark never pays the contact solver's iterations)."""

import numpy as np
import pytest

from mjx_explorer.study import benchmark


@pytest.mark.slow
def test_settled_scene_starts_later_and_in_contact():
  free = benchmark.Scene("peg", "capsule", ["l_corner"], 10, True)
  pressed = benchmark.Scene("peg", "capsule", ["l_corner"], 10, True, settle=6.0)
  assert free.contacts == 0.0
  assert np.allclose(np.asarray(pressed.state.d.time), 6.0, atol=1e-3)
  assert pressed.contacts > 0.0
  worlds, state = pressed.batch(3)  # tiled from the settled state, as bench_one times it
  assert np.allclose(np.asarray(state.d.time), 6.0, atol=1e-3)


def test_negative_settle_is_one_line(capsys):
  with pytest.raises(SystemExit) as e:
    benchmark.parse_args(["--settle", "-1"])
  assert e.value.code == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert "--settle" in err[-1] and "-1" in err[-1]


def test_donated_costs_compile_without_consuming_the_inputs():
  import jax
  import jax.numpy as jnp
  x = jnp.ones((4, 256))
  loop = lambda x: jax.lax.fori_loop(0, 10, lambda i, y: y * 1.0001 + 1.0, x)  # noqa: E731
  cost = benchmark.donated_costs([("p", jax.jit(loop, donate_argnums=(0,)), (x,))])
  assert cost["p"]["bytes accessed"] > 0
  assert float(x.sum()) == 1024.0  # still alive: the donated program was never called


def test_report_shows_the_donated_bytes_beside_bare():
  from mjx_explorer.study import bench_report
  prog = lambda kb, donated: {"compile_s": 1.0, "env_steps_per_s": 1e4, "xla_bytes": None,  # noqa: E731
                              "peak_bytes": None, "xla_cost": {"bytes accessed": kb * 16e3},
                              **({"xla_cost_donated": {"bytes accessed": donated * 16e3}})}
  row = {"robot": "panda", "n_walls": 40, "wall_geom": "capsule", "batch": 16, "steps": 100,
         "bare": prog(461.2, 416.8), "explorer": prog(563.9, 454.2), "ratio": 1.0,
         "ratio_cpu_time": 1.0}
  text = bench_report.table([row], gpu=False)
  assert "| 40 capsule | 16 | 416.8 | 454.2 | 1.090 | - | - |" in text
  del row["explorer"]["xla_cost_donated"]
  assert "donated" not in bench_report.table([row], gpu=False)


def test_launched_ops_count_the_loop_bodies_not_the_entry():
  """``bench_measure.launched_ops``: a second unfused operation in a loop body adds to the
  count, the same operation outside any loop does not (the entry runs once per call)."""
  import jax
  import jax.numpy as jnp
  from mjx_explorer.study import bench_measure

  def loop(n_sorts, outside=0):
    def body(_, x):
      for _ in range(n_sorts):
        x = jnp.sort(x[::-1]) * 1.5
      return x

    def f(x):
      for _ in range(outside):
        x = jnp.sort(x[::-1])
      return jax.lax.fori_loop(0, 3, body, x)
    return bench_measure.launched_ops(jax.jit(f).lower(jnp.arange(8.0)).compile())

  one, two = loop(1), loop(2)
  assert 0 < one < two
  assert loop(1, outside=2) == one
  assert bench_measure.launched_ops(jax.jit(jnp.sort).lower(jnp.arange(8.0)).compile()) == 0


def test_profile_table_shows_launched_ops_only_where_measured():
  from mjx_explorer.study import bench_report

  def entry(rate, ops=None):
    e = {"env_steps_per_s": rate, "best_env_steps_per_cpu_s": rate, "times_s": [1.0],
         "compile_s": 1.0, "xla_cost": {}, "history_copies": None}
    return e if ops is None else {**e, "launched_ops": ops}

  def table(ops):
    p = {"batch": 4, "wall_geom": "capsule", "steps": 10, "on_gpu": False,
         "bare": entry(2e4, 300 if ops else None),
         "variants": [{**entry(1e4, 530 if ops else None), "variant": "full explorer", "what": "x"}]}
    return bench_report.profile_table(p)

  assert "ops / step" not in table(False)
  with_ops = table(True)
  assert "| copies | ops / step |" in with_ops and "| - | 530 | 1.0 |" in with_ops
