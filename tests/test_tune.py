"""Tuning: relaxed planner vs exact, pathwise gradients vs finite differences, the NaN guard,
the projection, config errors, and small tuning runs with both estimators (peg, CPU)."""

import json
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import cli, experiment, metrics, params as params_lib, planner, relaxed
from mjx_explorer import rollout, tune

DT = 0.001
P = params_lib.make("self-tuning")


# ----------------------------------------------------------------- toy closed loop (no MJX)


def _toy(step_fn, state, params, n, x_wall=0.02, walls_until=None):
  """A quasi-static planar contact: the robot follows x_d with a lag, clipped to the free
  region x <= x_wall, y >= -5 mm (a corner); F = K (x - x_d), K = 1000 N/m. The walls vanish
  at step ``walls_until`` (a released contact). Returns per-step (mode, x_d, |F|)."""
  def body(carry, t):
    s, x = carry
    x_free = x + 0.2 * (s.x_des - x)
    on = jnp.ones(()) if walls_until is None else (t < walls_until).astype(jnp.float32)
    x_t = jnp.where(on > 0, jnp.clip(x_free, jnp.array([-1.0, -0.005]),
                                     jnp.array([x_wall, 1.0])), x_free)
    f = 1000.0 * (x_t - s.x_des) * on
    s = step_fn(s, x_t, f, params, DT)
    return (s, x_t), (s.mode, s.x_des, jnp.sqrt(jnp.sum(f * f) + 1e-12))
  _, out = jax.lax.scan(body, (state, jnp.zeros(2)), jnp.arange(n))
  return out


def _start(kind, temperature=None):
  x0, heading = jnp.zeros(2), jnp.array([1.0, -0.3])
  if kind == "exact":
    return planner.init(x0, heading)
  return relaxed.init(x0, heading, temperature)


def _transitions(modes):
  modes = np.asarray(modes)
  return [int(modes[0])] + [int(m) for m in modes[1:][np.diff(modes) != 0]]


@pytest.mark.parametrize("overrides, walls_until, expected", [
    ({}, 3000, [planner.EXPLORE, planner.BOUNCE, planner.EXPLORE]),
    ({"f_abort": 15.0}, None, [planner.EXPLORE, planner.ERROR]),
])
def test_relaxed_planner_equals_exact_planner_at_low_temperature(overrides, walls_until,
                                                                 expected):
  """Same closed loop, exact and relaxed (T = 1e-5): same mode at every step, same x_d."""
  p = P.replace(**{k: jnp.float32(v) for k, v in overrides.items()})
  run = jax.jit(lambda s: _toy(relaxed.step if isinstance(s, relaxed.RelaxedState)
                               else planner.step, s, p, 4500, walls_until=walls_until))
  mode_e, x_e, _ = run(_start("exact"))
  mode_r, x_r, _ = run(_start("relaxed", 1e-5))
  assert _transitions(mode_e) == expected  # the scenario visits the modes it should
  np.testing.assert_array_equal(np.asarray(mode_r), np.asarray(mode_e))
  np.testing.assert_allclose(np.asarray(x_r), np.asarray(x_e), atol=1e-6)
  # At a working temperature the same loop differs but the mode weights stay a distribution.
  s = relaxed.init(jnp.zeros(2), jnp.array([1.0, -0.3]), 0.5)
  final = jax.jit(lambda s: jax.lax.fori_loop(0, 2500, lambda i, s: relaxed.step(
      s, s.x_des - jnp.array([0.0, 0.003]), jnp.array([0.0, 6.0]), p, DT), s))(s)
  assert np.all(np.asarray(final.w) >= 0) and abs(float(jnp.sum(final.w)) - 1.0) < 1e-5


def test_soft_metrics_equal_hard_metrics_at_low_temperature():
  """A hand-made pass through an exit: soft CT, F_avg, ED, success = metrics.update's."""
  world = types.SimpleNamespace(exit=jnp.array([0.1, 0.0]), exit_dir=jnp.array([1.0, 0.0]),
                                exit_halfwidth=jnp.float32(0.0225))
  xs = np.stack([np.linspace(0.0, 0.12, 300), 0.002 * np.sin(np.arange(300) / 7.0)], 1)
  fs = np.stack([3.0 + np.cos(np.arange(300) / 5.0), np.zeros(300)], 1)
  hard, soft = metrics.init(jnp.zeros(3)), relaxed.soft_init(jnp.zeros(2))
  for x, f in zip(jnp.asarray(xs, jnp.float32), jnp.asarray(fs, jnp.float32)):
    past = bool(x[0] > 0.1)
    hard = metrics.update(hard, x, x, f, f, jnp.int32(0), jnp.bool_(past), jnp.bool_(False),
                          jnp.bool_(False))
    soft = relaxed.soft_update(soft, world, x, f, P, 1e-5)
  h = metrics.summarize(hard, 0, DT)
  s = {k: float(v) for k, v in relaxed.soft_summary(soft, DT).items()}
  assert h["success"] and s["success"] == pytest.approx(1.0, abs=1e-4)
  assert s["ct"] == pytest.approx(float(h["ct"]), abs=DT)
  assert s["f_avg"] == pytest.approx(float(h["f_avg"]), rel=1e-3)
  assert s["ed"] == pytest.approx(float(h["ed"]), rel=1e-3)


def test_relaxed_threshold_gradients_match_finite_differences_on_the_toy_contact():
  """d mean|F| / d(f_low, f_high) through the relaxed planner on a sliding toy contact."""
  def mean_force(th):
    p = P.replace(f_low=th[0], f_high=th[1])
    return jnp.mean(_toy(relaxed.step, _start("relaxed", 0.5), p, 1300, x_wall=0.5)[2])
  th = jnp.array([5.0, 7.0])
  grad = np.asarray(jax.jit(jax.grad(mean_force))(th))
  f = jax.jit(mean_force)
  h = 0.05
  fd = np.array([(float(f(th.at[i].add(h))) - float(f(th.at[i].add(-h)))) / (2 * h)
                 for i in range(2)])
  assert np.all(np.abs(fd) > 1e-3)  # both thresholds matter here
  np.testing.assert_allclose(grad, fd, rtol=0.05)


# ------------------------------------------------------------------ gradients through MJX


STRAIGHT = """name = "{name}"
description = "test channel"
channel_width = 0.045
wall_thickness = 0.01
wall_height = 0.04
origin = [0.50, -0.10]
heading = 0.0
segments = [{{ line = 0.12 }}]
"""

GRAD_NAMES = ("k_max", "k_min")
GRAD_LO, GRAD_HI = np.array([300.0, 100.0]), np.array([1500.0, 1000.0])


@pytest.fixture(scope="module")
def press(tmp_path_factory):
  """Two pegs touching the side walls of a straight channel, pushing into them at 20 deg from
  the normal (static friction holds them: a contact without impacts or stick-slip), 0.7 s,
  v_constE 0.01 m/s; the relaxed planner at T = 1; the compiled per-instance value-and-grad."""
  path = tmp_path_factory.mktemp("press") / "straight.toml"
  path.write_text(STRAIGHT.format(name="straight"))
  instances = [experiment.Instance(str(path), lateral=-0.0076, heading=-70.0, seed=1),
               experiment.Instance(str(path), lateral=0.0076, heading=70.0, seed=2)]
  scene_cfg = experiment.scene_for(instances, robot="peg")
  cfg = rollout.RolloutConfig(scene=relaxed.differentiable_scene(scene_cfg), duration=0.7,
                              planner="relaxed")
  fn = tune.grad_program(cfg, GRAD_NAMES, tune.Objective(), 1.0, 0)
  model = relaxed.differentiable_model(scene_cfg)
  base = params_lib.make("self-tuning", v_explore=0.01, noise_std=0.0)
  u0 = (np.array([1000.0, 300.0]) - GRAD_LO) / (GRAD_HI - GRAD_LO)
  run = lambda u, worlds: fn(model, base,
                             jnp.asarray(GRAD_LO, jnp.float32), jnp.asarray(GRAD_HI, jnp.float32),
                             jnp.asarray(u, jnp.float32), worlds, experiment.keys(instances))
  return types.SimpleNamespace(run=run, u0=u0, worlds=experiment.worlds(scene_cfg, instances))


def test_pathwise_gradient_through_mjx_matches_central_differences(press):
  """jax.grad through 700 steps of MJX + relaxed planner vs central FD in (k_max, k_min).

  The thresholds' derivatives are checked on the toy contact above: through MJX they act
  by turning the peg along the wall, and the sliding contact that follows is intermittent
  (the peg hops along the wall, docs/TUNING.md): F_avg then wiggles by ~0.005 N under 0.2 %
  changes of f_high, so no finite difference measures a derivative there.
  """
  j0, g, met = press.run(press.u0, press.worlds)
  g = np.asarray(g, np.float64)
  assert np.all(np.isfinite(g)) and np.all(np.asarray(met["f_avg"]) > 2.0)  # in contact
  # Steps of 4 % of the bound range (48 N/m, 36 N/m): contact events make the objective
  # wiggle below that scale (FD with 0.5-1 % steps scatters by +-50 %); above it the slope
  # is what the optimiser follows.
  h = 0.04
  fd = np.zeros_like(g)
  for i in range(2):
    e = np.zeros(2)
    e[i] = h
    jp, _, _ = press.run(press.u0 + e, press.worlds)
    jm, _, _ = press.run(press.u0 - e, press.worlds)
    fd[:, i] = (np.asarray(jp, np.float64) - np.asarray(jm, np.float64)) / (2 * h)
  g_mean, fd_mean = g.mean(0), fd.mean(0)
  assert np.all(np.abs(fd_mean) > 0.1)  # both parameters move the objective
  cos = g_mean @ fd_mean / (np.linalg.norm(g_mean) * np.linalg.norm(fd_mean))
  assert cos > 0.95, (g, fd)
  np.testing.assert_allclose(g_mean, fd_mean, rtol=0.2)


def test_nonfinite_instance_gradients_are_counted_and_left_out(press):
  """One instance's objective made NaN (its maze length): counted, excluded, not averaged.

  Its NaN cotangent also trips the per-step barrier in every step (counted in cut_steps),
  so its gradient row comes back finite: the instance is left out because its value is not.
  """
  poisoned = press.worlds.replace(length=press.worlds.length.at[1].set(jnp.nan))
  j, g, met = press.run(press.u0, poisoned)
  j, g, cut = np.asarray(j), np.asarray(g), np.asarray(met["cut_steps"])
  assert np.isfinite(j[0]) and not np.isfinite(j[1])
  assert cut[0] == 0 and cut[1] > 0
  value, grad, n_bad = tune.finite_mean(j, g)
  assert n_bad == 1
  assert value == pytest.approx(float(j[0]))
  np.testing.assert_allclose(grad, g[0], rtol=1e-6)
  # The same guard on ES pair differences: a NaN pair is dropped and counted.
  diff = np.array([1.0, np.nan, 3.0])
  eps = np.ones((3, 2))
  _, grad, n_bad = tune.finite_mean(diff, diff[:, None] * eps)
  assert n_bad == 1 and np.allclose(grad, [2.0, 2.0])
  assert tune.finite_mean(np.array([np.nan]), np.ones((1, 2)))[2] == 1


# ------------------------------------------------------------------------- projection


def _config(**tune_bounds):
  data = {"tune": {k: list(v) for k, v in tune_bounds.items()},
          "train": {"mazes": ["l_corner"]}, "heldout": {"mazes": ["maze2"]}}
  return tune.parse_config(data, "test.toml")


def test_projection_keeps_bounds_and_orderings():
  config = _config(k_max=(300.0, 1500.0), k_min=(100.0, 1200.0), f_low=(2.0, 9.0),
                   f_high=(3.0, 12.0), f_abort=(10.0, 70.0))
  rng = np.random.default_rng(0)
  for u in rng.uniform(-1.5, 2.5, size=(500, len(config.names))):
    v = tune.project_values(config, tune.from_unit(config, u))
    assert tune.feasible(config, v), v
    assert v["k_min"] <= v["k_max"] and v["f_low"] < v["f_high"] < v["f_abort"]
  # A feasible point is left alone.
  inside = tune.from_unit(config, np.full(len(config.names), 0.5))
  inside.update(k_min=400.0, k_max=900.0, f_low=4.0, f_high=6.0, f_abort=40.0)
  assert tune.project_values(config, inside) == pytest.approx(inside)


# ---------------------------------------------------------------------- config errors


@pytest.mark.parametrize("tune_table, params_table, field", [
    ("k_min = [1200.0, 1500.0]\nk_max = [300.0, 1000.0]", "", "k_min"),   # k_min > k_max always
    ("f_high = [3.0, 4.5]", "", "f_high"),                 # below the fixed f_low = 5
    ("f_low = [2.0, 8.0]\nf_high = [3.0, 12.0]", "f_abort = 2.5", "f_abort"),
    ("k_min = [100.0, 250.0]", "", "k_min"),               # paper's 300 outside the bounds
    ("k_max = [-10.0, 1500.0]", "", "k_max"),              # stiffness must stay > 0
    ("k_maxx = [1.0, 2.0]", "", "k_maxx"),
    ("f_low = [6.0, 8.0]", "profile = \"self-tuning\"\nf_low = 9.0", "f_low"),
    ("reading = [0.0, 2.0]", "", "reading"),               # a discrete choice, not tunable
    ("k_max = [300.0, 1500.0]", "reading = 1", "reading"), # the relaxed planner has reading 0
])
def test_infeasible_config_fails_before_compute_and_writes_nothing(
    tmp_path, capsys, tune_table, params_table, field):
  path = tmp_path / "bad.toml"
  path.write_text(f"[params]\n{params_table}\n[tune]\n{tune_table}\n"
                  "[train]\nmazes = [\"l_corner\"]\n[heldout]\nmazes = [\"maze2\"]\n")
  out = tmp_path / "out"
  assert cli.main(["tune", str(path), "--out", str(out), "--quiet"]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and err[0].startswith("mjx-explorer: error:"), err
  assert "bad.toml" in err[0] and field in err[0], err[0]
  assert not out.exists()


# ---------------------------------------------------------------------------- tuning runs


BEND = """name = "{name}"
description = "test bend"
channel_width = 0.045
wall_thickness = 0.01
wall_height = 0.04
origin = [0.50, 0.0]
heading = {heading}
arc_step = 60.0
segments = [{{ line = {line} }}, {{ arc = {radius}, turn = {turn} }}, {{ line = 0.01 }}]
"""

TRAIN = [("a1", 0.0, 0.04, 0.07, 50.0), ("a2", 90.0, 0.04, 0.08, -45.0),
         ("a3", 45.0, 0.035, 0.06, 60.0), ("a4", -30.0, 0.04, 0.07, -55.0)]
HELDOUT = [("h1", 10.0, 0.04, 0.075, 48.0), ("h2", 120.0, 0.04, 0.065, -50.0),
           ("h3", -60.0, 0.038, 0.07, 52.0)]


@pytest.fixture(scope="module")
def bends(tmp_path_factory):
  root = tmp_path_factory.mktemp("bends")
  paths = {}
  for name, heading, line, radius, turn in TRAIN + HELDOUT:
    paths[name] = root / f"{name}.toml"
    paths[name].write_text(BEND.format(name=name, heading=heading, line=line, radius=radius,
                                       turn=turn))
  return paths


def _write_config(path, bends, estimator, out):
  # 4 training and 6 held-out instances, 2 ES pairs: the ES batch (2 * 2 + 1) x 4 equals the
  # evaluation batch 2 x (4 + 6), so both runs share one compiled exact program.
  train = ", ".join(f'"{bends[n]}"' for n, *_ in TRAIN)
  held = ", ".join(f'"{bends[n]}"' for n, *_ in HELDOUT)
  path.write_text(f"""name = "test_{estimator}"
robot = "peg"
duration = 3.5
estimator = "{estimator}"
iterations = 4
out = "{out}"
[objective]
w_ct = 10.0
penalty = 20.0
[params]
profile = "self-tuning"
[tune]
k_max = [300.0, 1500.0]
k_min = [50.0, 1000.0]
f_low = [2.0, 8.0]
f_high = [3.0, 12.0]
[optimizer]
lr = 0.08
[grad]
temperature = 0.5
[es]
population = 2
sigma = 0.05
[train]
mazes = [{train}]
lateral = [-0.004, 0.004]
heading = [-5.0, 5.0]
[heldout]
mazes = [{held}]
starts = 2
lateral = [-0.004, 0.004]
heading = [-5.0, 5.0]
""")


@pytest.mark.parametrize("estimator", ["grad", "es"])
def test_tuning_from_the_paper_values_lowers_the_heldout_objective(tmp_path, bends, estimator):
  """A few Adam steps from the paper's values lower the exact planner's held-out objective."""
  cfg_path, out = tmp_path / "tune.toml", tmp_path / "out"
  _write_config(cfg_path, bends, estimator, out)
  assert cli.main(["tune", str(cfg_path), "--quiet"]) == 0
  history = (out / "history.csv").read_text().splitlines()
  assert len(history) == 1 + 4 and history[0].startswith("iteration,estimator,objective")
  report = (out / "report.md").read_text()
  assert "held-out" in report and estimator in report
  tuned = json.loads((out / "tuned.json").read_text())
  assert set(tuned) == set(params_lib.FIELDS)
  config = tune.load_config(cfg_path)
  assert tune.feasible(config, tuned)
  # The file is what `run --params` and sweep configs read.
  values = cli.load_params_file(str(out / "tuned.json"))
  assert params_lib.to_dict(cli.profile_params("self-tuning", values)) == pytest.approx(tuned)
  before, after = _heldout_objectives(report)
  assert after < before, report


def _heldout_objectives(report):
  rows = [line.split("|") for line in report.splitlines() if line.startswith("| held-out |")]
  return float(rows[0][4]), float(rows[1][4])
