"""The C physics backend (``loop/backend_c.py``) against the MJX rollout, its oracle.

Free space: the same trajectory and force estimate (within 1e-5 m and 1e-3 N over 0.5 s,
with noise, bias, delay, joint friction); in contact: the same true contact force on the
peg (the C contact sensor against MJX's contact solution); per-instance models; refusals.
"""

import dataclasses

import jax
import numpy as np
import pytest

import peg_batch
from mjx_explorer import params
from mjx_explorer.loop import backend_c
from mjx_explorer.loop import rollout
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.loop import runner as runner_lib

pytestmark = pytest.mark.xdist_group(__name__)  # one worker: the module-scoped runs once

X_TOL = 1e-5  # m
F_TOL = 1e-3  # N

# Observables beyond the bare law: torque noise, bias, a 3-step delay, joint friction.
PARAMS = dict(noise_std=0.2, bias_x=0.3, bias_y=-0.2, latency=3.0, joint_friction=1.0)


def _cfg(robot, instances, duration, trace_every=10):
  return rollout.RolloutConfig(scene=instances_lib.scene_for(instances, robot=robot),
                               duration=duration, trace_every=trace_every, block=100)


def _both(cfg, instances, p):
  """(C metrics, C trace, MJX metrics, MJX trace) of the same batch."""
  worlds, keys = instances_lib.worlds(cfg.scene, instances), instances_lib.keys(instances)
  c = backend_c.Runner(cfg, segment=cfg.duration).run(worlds, p, keys)
  m = runner_lib.Runner(cfg, segment=cfg.duration).run(worlds, p, keys)
  return (*c, *m)


@pytest.fixture(scope="module")
def peg_runs():
  """Peg on l_corner for 0.5 s: free space (0), into the side wall (1), the same with
  another friction (2)."""
  instances = [instances_lib.Instance("l_corner", seed=3),
               instances_lib.Instance("l_corner", heading=-90.0, seed=4),
               instances_lib.Instance("l_corner", heading=-90.0, seed=4, friction=0.9)]
  cfg = _cfg("peg", instances, 0.5)
  return _both(cfg, instances, params.make("self-tuning", **PARAMS))


def _assert_free_space_equal(c_trace, m_trace, lanes):
  for field, tol in (("x", X_TOL), ("x_des", X_TOL), ("f_est", F_TOL), ("f_true", F_TOL)):
    a, b = (np.asarray(getattr(t, field))[:, lanes] for t in (c_trace, m_trace))
    assert a.shape == b.shape and a.shape[0] == 50
    np.testing.assert_allclose(a, b, atol=tol, rtol=0, err_msg=field)


def test_peg_free_space_matches_mjx(peg_runs):
  c_met, c_trace, m_met, m_trace = peg_runs
  _assert_free_space_equal(c_trace, m_trace, [0])
  assert set(c_met) == set(m_met)  # the same metrics structure
  np.testing.assert_allclose(c_met["ed"][0], m_met["ed"][0], atol=X_TOL)
  np.testing.assert_allclose(c_met["dx_max"][0], m_met["dx_max"][0], atol=X_TOL)
  np.testing.assert_allclose(c_met["f_avg"][0], m_met["f_avg"][0], atol=F_TOL)
  np.testing.assert_allclose(np.asarray(c_trace.t), np.asarray(m_trace.t), atol=2e-5)


def test_peg_contact_force_matches_mjx(peg_runs):
  """Headed into the wall: C's contact sensor and MJX's contact solution give the same true
  force on the peg (sign and size), and the estimate follows it."""
  c_met, c_trace, m_met, m_trace = peg_runs
  assert m_met["f_peak_true"][1] > 1.0  # it does touch the wall within 0.5 s
  f_c, f_m = (np.asarray(t.f_true)[:, 1] for t in (c_trace, m_trace))
  touching = np.linalg.norm(f_m, axis=-1) > 0.5
  assert touching.sum() >= 5
  cos = np.sum(f_c[touching] * f_m[touching], -1) / (
      np.linalg.norm(f_c[touching], axis=-1) * np.linalg.norm(f_m[touching], axis=-1))
  assert cos.min() > 0.95
  np.testing.assert_allclose(c_met["f_peak_true"][1], m_met["f_peak_true"][1], rtol=0.2)
  np.testing.assert_allclose(c_met["f_avg"][1], m_met["f_avg"][1], rtol=0.2)


def test_per_instance_contact_field_changes_the_c_rollout(peg_runs):
  c_met = peg_runs[0]
  assert c_met["f_peak_true"][0] == 0.0 and c_met["f_peak_true"][1] > 1.0
  assert not np.isclose(c_met["x_final"][1], c_met["x_final"][2], atol=1e-6, rtol=0).all()


def test_per_instance_models_two_mazes_two_contact_patterns():
  """One batch, two members of a maze family (l_corner with a 45 mm and an 80 mm channel),
  the same start and controller headed at the side wall: only the narrow one touches
  within 0.5 s, so each instance runs its own compiled model."""
  instances = [instances_lib.Instance("l_corner", heading=-90.0, seed=1, channel_width=w)
               for w in (0.045, 0.08)]
  cfg = _cfg("peg", instances, 0.5, trace_every=0)
  worlds, keys = instances_lib.worlds(cfg.scene, instances), instances_lib.keys(instances)
  models = backend_c.c_models(cfg.scene, worlds)
  assert models[0] is not models[1]
  runner = runner_lib.Runner(dataclasses.replace(cfg, backend="c"), segment=0.5)
  met, _ = runner.run(worlds, params.make("self-tuning"), keys)
  assert met["f_peak_true"][0] > 0.5 and met["f_peak_true"][1] == 0.0
  again, _ = runner.run(worlds, params.make("self-tuning"), keys)  # a fresh C batch
  assert runner.programs == 1  # one compiled step per batch width
  for k in met:
    np.testing.assert_array_equal(met[k], again[k], err_msg=k)


@pytest.mark.slow
def test_panda_free_space_matches_mjx():
  """The Panda (7 joints, Jacobian from C's cdof, null space, torque-rate limit, Gaz
  friction) in free space: the same trajectory and estimate as MJX over 0.5 s."""
  instances = [instances_lib.Instance("l_corner", lateral=0.002, seed=5)]
  cfg = _cfg("panda", instances, 0.5)
  c_met, c_trace, m_met, m_trace = _both(cfg, instances, params.make("self-tuning", **PARAMS))
  _assert_free_space_equal(c_trace, m_trace, [0])
  for k in ("ed", "dx_max"):
    np.testing.assert_allclose(c_met[k], m_met[k], atol=X_TOL)


def test_bad_backend_and_unsupported_options_fail_in_one_line():
  for bad in (lambda: backend_c.check_backend("gpu"),
              lambda: rollout.RolloutConfig(backend="gpu")):
    with pytest.raises(ValueError, match="backend") as err:
      bad()
    assert "\n" not in str(err.value)
  instances = [instances_lib.Instance("l_corner")]
  cfg = _cfg("peg", instances, 0.1, trace_every=0)
  windowed = dataclasses.replace(cfg, scene=dataclasses.replace(cfg.scene, window=4))
  stubbed = dataclasses.replace(cfg, stages=dataclasses.replace(cfg.stages,
                                                                physics=lambda m, d: d))
  for bad in (windowed, stubbed):
    with pytest.raises(ValueError, match="backend 'c'") as err:
      backend_c.Runner(bad)
    assert "\n" not in str(err.value)
  assert backend_c.refusal(cfg, observe=lambda s, r: r.x) is not None
  assert backend_c.refusal(cfg) is None


SWEEP = """\
name = "t"
instances = 4
robot = "peg"
duration = 1.0

[world]
mazes = ["l_corner"]
"""


def test_sweep_config_key_and_run_flag():
  """``backend`` in a sweep config reaches ``SweepConfig`` and its hash (absent for MJX, so
  earlier sweeps keep theirs); with a window it is refused in one line; ``run --backend``."""
  import tomllib

  from mjx_explorer import cli
  from mjx_explorer.user_input import UserError
  from mjx_explorer.study import configs

  mjx_cfg = configs.parse_sweep(tomllib.loads(SWEEP))
  c_cfg = configs.parse_sweep(tomllib.loads('backend = "c"\n' + SWEEP))
  assert (mjx_cfg.backend, c_cfg.backend) == ("mjx", "c")
  assert "backend" not in mjx_cfg.to_dict() and c_cfg.to_dict()["backend"] == "c"
  assert mjx_cfg.hash != c_cfg.hash
  for bad in ('backend = "gpu"\n', 'backend = "c"\nwindow = 16\n'):
    with pytest.raises(UserError, match="backend") as err:
      configs.parse_sweep(tomllib.loads(bad + SWEEP))
    assert "\n" not in str(err.value)
  args = cli.build_parser().parse_args(["run", "--backend", "c"])
  assert args.backend == "c"


# ---------------------------------------------------------------------------- where it is used


def test_default_backend_rule(monkeypatch):
  """One rule (configs.default_backend): "mjx" under a cone the C backend's equivalence does
  not hold under; under one it holds under, "c" on a CPU and "mjx" on a GPU, and "mjx" with
  the wall window. Absent keys of sweep, tune and calibrate configs and run's flag take it."""
  import tomllib

  from mjx_explorer.study import calibrate, configs
  assert "pyramidal" not in configs.C_EQUIVALENT_CONES  # the engines' friction differs (M15)
  assert configs.default_backend("cpu") == configs.default_backend("gpu") == "mjx"
  assert configs.parse_sweep(tomllib.loads(SWEEP)).backend == "mjx"
  assert configs.parse_tune(tomllib.loads(TUNE)).backend == "mjx"
  assert calibrate.parse(tomllib.loads(CALIBRATE)).backend == "mjx"
  monkeypatch.setattr(configs, "C_EQUIVALENT_CONES", ("elliptic",))
  assert (configs.default_backend("cpu", "elliptic"), configs.default_backend("gpu", "elliptic"),
          configs.default_backend("cpu", "elliptic", window=16),
          configs.default_backend("cpu")) == ("c", "mjx", "mjx", "mjx")
  elliptic = configs.parse_sweep(tomllib.loads('cone = "elliptic"\n' + SWEEP))
  assert elliptic.backend == configs.default_backend(cone="elliptic") == "c"  # this is a CPU
  windowed = configs.parse_sweep(tomllib.loads('cone = "elliptic"\nwindow = 16\n' + SWEEP))
  assert windowed.backend == "mjx"
  assert configs.parse_tune(tomllib.loads(TUNE)).backend == "mjx"  # tune has no cone
  monkeypatch.setattr(configs, "C_EQUIVALENT_CONES", tuple(configs.scene_lib.CONES))
  assert configs.parse_tune(tomllib.loads(TUNE)).backend == "c"


def test_run_takes_the_default_backend_rule(monkeypatch):
  """``run`` without --backend asks configs.default_backend with its --cone and --window."""
  from mjx_explorer import cli
  from mjx_explorer.study import configs
  asked = []

  class Stop(Exception):
    pass

  def rule(platform=None, cone="pyramidal", window=0):
    asked.append((cone, window))
    raise Stop
  monkeypatch.setattr(configs, "default_backend", rule)
  with pytest.raises(Stop):
    cli.main(["run", "--robot", "peg", "--maze", "l_corner", "--cone", "elliptic",
              "--no-plot", "--quiet", "--out", "/nonexistent/never"])
  assert asked == [("elliptic", 0)]


TUNE = """\
name = "t"
robot = "peg"
duration = 0.3
estimator = "zeroth"
iterations = 1

[tune]
k_max = [300.0, 1500.0]

[train]
mazes = ["l_corner"]

[heldout]
mazes = ["maze1"]
"""

CALIBRATE = """\
name = "t"
robot = "peg"
duration = 1.0
starts = 1
candidates = 2

[factors]
friction = [0.3, 0.6]
"""


def test_tune_and_calibrate_take_the_backend_and_refuse_grad_on_c():
  """``backend`` reaches TuneConfig and CalibrateConfig (and the calibration's hash, absent
  for MJX); the pathwise estimators on "c" and an unknown backend fail in one line."""
  import tomllib

  from mjx_explorer.user_input import UserError
  from mjx_explorer.study import calibrate, configs
  assert configs.parse_tune(tomllib.loads('backend = "c"\n' + TUNE)).backend == "c"
  for est in ("grad", "blend"):
    with pytest.raises(UserError, match="backend") as err:
      configs.parse_tune(tomllib.loads('backend = "c"\n' + TUNE.replace(
          'estimator = "zeroth"', f'estimator = "{est}"')))
    assert "\n" not in str(err.value) and "pathwise" in str(err.value)
  mjx_cal = calibrate.parse(tomllib.loads(CALIBRATE))
  c_cal = calibrate.parse(tomllib.loads('backend = "c"\n' + CALIBRATE))
  assert c_cal.backend == "c" and "backend" not in mjx_cal.to_dict()
  assert c_cal.to_dict()["backend"] == "c" and c_cal.hash != mjx_cal.hash
  for parse, text in ((configs.parse_tune, TUNE), (calibrate.parse, CALIBRATE)):
    with pytest.raises(UserError, match="backend") as err:
      parse(tomllib.loads('backend = "gpu"\n' + text))
    assert "\n" not in str(err.value)


@pytest.mark.slow
def test_tune_exact_program_on_c_matches_mjx():
  """The gradient-free estimators' exact rollout (tune.exact_program) on the C backend: the
  same objective and metrics as on MJX over 0.3 s of free space (peg), per instance.
  Slow (about 90 s on 2 busy cores: two compiles); its parts: the C runner against MJX
  (test_peg_free_space_matches_mjx), the config (test_tune_and_calibrate_take_the_backend...)."""
  import tomllib

  from mjx_explorer.study import configs, tune
  config = configs.parse_tune(tomllib.loads(TUNE))
  tuner = tune.Tuner(config)
  batched = params.stack([params.Params(**config.init)] * len(tuner.train))
  out = {}
  for backend in ("mjx", "c"):
    cfg = dataclasses.replace(tuner.cfg, backend=backend)
    j, met = tune.exact_program(cfg, config.objective)(tuner.model, batched, tuner.train.worlds,
                                                       tuner.train.keys)
    out[backend] = (np.asarray(j), {k: np.asarray(v) for k, v in met.items()})
  np.testing.assert_allclose(out["c"][0], out["mjx"][0], atol=1e-4, rtol=0)
  assert np.all(np.isfinite(out["c"][0]))
  for k in ("success", "ed"):
    np.testing.assert_allclose(out["c"][1][k], out["mjx"][1][k], atol=X_TOL, rtol=0, err_msg=k)


def test_c_options_change_the_c_models():
  """``backend_c.C_OPTIONS`` (the C models' MjOption overrides, used by
  scripts/backend_diverge.py) reaches every compiled model and its cache key; empty (the
  default): the scene's own options, MJX's (solver iterations 4, ls_iterations 4)."""
  instances = [instances_lib.Instance("l_corner")]
  cfg = _cfg("peg", instances, 0.1, trace_every=0)
  worlds = instances_lib.worlds(cfg.scene, instances)
  assert backend_c.C_OPTIONS == {}
  m0 = backend_c.c_models(cfg.scene, worlds)[0]
  assert (m0.opt.iterations, m0.opt.ls_iterations) == (cfg.scene.solver_iterations,
                                                      cfg.scene.ls_iterations)
  backend_c.C_OPTIONS["iterations"] = 17
  try:
    m1 = backend_c.c_models(cfg.scene, worlds)[0]
  finally:
    backend_c.C_OPTIONS.clear()
  assert m1 is not m0 and m1.opt.iterations == 17
  assert backend_c.c_models(cfg.scene, worlds)[0] is m0


_CAPSULE_BOX = """<mujoco><worldbody>
  <geom name="wall" type="box" size="0.01273065 0.005 0.02" pos="0.60586208 -0.09149095 0.12"
        quat="0.99785892351600392 0 0 0.065403124997832254"/>
  <body pos="0.5955207001324726 -0.1126470724469285 0.12946990221894267"
        quat="-0.00043692950721015708 0.99999971988583991 0.00046315690117182401 0.00039345461385207611">
    <freejoint/><geom name="peg" type="capsule" size="0.015 0.0125" mass="0.1"/></body>
</worldbody></mujoco>"""
"""The peg and box wall 8 of maze 1 at t = 11.4 s of an MJX Panda run (docs/BENCHMARKS.md
"Why they part"): the peg 0.38 mm inside the wall."""


def test_mjx_capsule_box_misses_a_contact_that_mujoco_c_finds():
  """The cause of the Panda equivalence failure, as a two-geom model: MuJoCo C (and the
  distance by hand: the capsule's axis sampled against the box, less the radius) puts the
  peg 0.38 mm inside the box; MJX's capsule-box collision (mujoco-mjx 4.1.0) returns no
  contact (distance 1.0). If an MJX release finds it, this fails: rerun the equivalence
  sweep (scripts/backend_equivalence.py) and update docs/BENCHMARKS.md."""
  import mujoco
  from mujoco import mjx
  m = mujoco.MjModel.from_xml_string(_CAPSULE_BOX)
  d = mujoco.MjData(m)
  mujoco.mj_forward(m, d)
  c_dist = sorted(float(c.dist) for c in d.contact[:d.ncon])
  assert len(c_dist) == 2 and abs(c_dist[0] + 3.817e-4) < 2e-6
  rot = d.geom_xmat[0].reshape(3, 3)
  axis = d.geom_xmat[1].reshape(3, 3)[:, 2]
  pts = d.geom_xpos[1] + np.linspace(-0.0125, 0.0125, 4001)[:, None] * axis
  local = (pts - d.geom_xpos[0]) @ rot
  by_hand = np.min(np.linalg.norm(local - np.clip(local, -m.geom_size[0], m.geom_size[0]),
                                  axis=1)) - 0.015
  assert abs(by_hand - c_dist[0]) < 1e-6
  mx = mjx.put_model(m)
  jax_d = jax.jit(mjx.forward)(mx, mjx.make_data(mx))
  mjx_dist = np.asarray(jax_d._impl.contact.dist)  # noqa: SLF001
  assert np.all(mjx_dist == 1.0), f"MJX now finds the contact ({mjx_dist}): see the docstring"


def test_the_model_cache_tells_apart_mazes_that_differ_only_in_a_screws_mass(tmp_path):
  """Two mazes alike but for their screw's mass and floor friction: each gets its own C
  model (the cache key holds the screw fields c_spec writes), with the maze's own mass."""
  paths = []
  for name, mass, mu in (("light", 0.002, 0.3), ("heavy", 0.08, 0.9)):
    paths.append(tmp_path / f"{name}.toml")
    paths[-1].write_text(peg_batch.STRAIGHT.format(extra=f"mass = {mass}\nfriction = {mu}"))
  instances = [instances_lib.Instance(str(p), seed=1) for p in paths]
  cfg = _cfg("peg", instances, 0.1, trace_every=0)
  models = backend_c.c_models(cfg.scene, instances_lib.worlds(cfg.scene, instances))
  masses = [float(m.body(m.geom("screw0").bodyid[0]).mass[0]) for m in models]
  assert models[0] is not models[1]
  assert masses == pytest.approx([0.002, 0.08])


def _assert_trees_equal(a, b, what):
  for (path, x), y in zip(jax.tree_util.tree_flatten_with_path(a)[0], jax.tree_util.tree_leaves(b)):
    x, y = np.asarray(x), np.asarray(y)
    assert x.shape == y.shape, (what, path)
    np.testing.assert_array_equal(x, y, err_msg=f"{what} {jax.tree_util.keystr(path)}")


def test_pipelined_parts_give_the_whole_batch_results_bit_for_bit():
  """``Runner(parts=2)`` (two C batches, the JAX step of one half beside the C step of the
  other) gives the metrics, the trace, the final JAX state and the final C state of the
  unsplit run exactly: the lanes are independent and the shared ring-buffer slot is every
  lane's. Peg on l_corner, free space and into the wall, with noise, bias, delay and joint
  friction; traced, and untraced with the run ending inside a segment (every lane times out
  at 0.25 s: the "all done?" break, then the pending C step of the last part)."""
  instances = [instances_lib.Instance("l_corner", seed=3),
               instances_lib.Instance("l_corner", heading=-90.0, seed=4),
               instances_lib.Instance("l_corner", heading=-90.0, seed=5, friction=0.9),
               instances_lib.Instance("l_corner", heading=180.0, seed=6)]
  p = params.make("self-tuning", **PARAMS)
  for cfg in (_cfg("peg", instances, 0.3),
              dataclasses.replace(_cfg("peg", instances, 0.25, trace_every=0), block=10)):
    worlds, keys = instances_lib.worlds(cfg.scene, instances), instances_lib.keys(instances)
    runs = []
    for parts in (1, 2):
      runner = backend_c.Runner(cfg, segment=0.1, parts=parts, timing=True)
      met, trace = runner.run(worlds, p, keys)
      batches = runner.last_batch if parts > 1 else [runner.last_batch]
      c_state = {f: np.concatenate([np.array(b.bind(f)) for b in batches])
                 for f in ("time", "qpos", "qvel", "qfrc_constraint")}
      runs.append((met, trace, runner.last_state, c_state, runner.timing.steps))
    (m1, t1, s1, c1, n1), (m2, t2, s2, c2, n2) = runs
    assert len(batches) == 2 and n1 == n2 == (300 if cfg.trace_every else 260)
    assert set(m1) == set(m2)
    for k in m1:
      np.testing.assert_array_equal(m1[k], m2[k], err_msg=k)
    if cfg.trace_every:
      assert np.asarray(t1.x).shape[:2] == (30, 4) and m1["f_peak_true"][1] > 1.0
      _assert_trees_equal(t1, t2, "trace")
    _assert_trees_equal(s1, s2, "state")
    _assert_trees_equal(c1, c2, "C state")
  assert backend_c.part_bounds(5, 2) == [(0, 3), (3, 5)]
  assert backend_c.part_bounds(1, 2) == [(0, 1)]
  assert [backend_c.default_parts(b) for b in (4, 64, 128, 256)] == [1, 1, 1, 2]
  with pytest.raises(ValueError, match="parts"):
    backend_c.Runner(cfg, parts=0)


def test_reset_to_start_puts_a_stepped_batch_back_where_a_fresh_one_starts():
  """``backend_c.reset_to_start`` (what ``Runner.batch`` and the benchmarks' rounds use):
  after steps under a torque, the positions, velocities, controls and derived fields equal
  a fresh batch's; and a rerun on the reset batch gives the first run's metrics exactly."""
  instances = [instances_lib.Instance("l_corner", seed=3),
               instances_lib.Instance("l_corner", heading=-90.0, seed=4)]
  cfg = _cfg("peg", instances, 0.1, trace_every=0)
  worlds, keys = instances_lib.worlds(cfg.scene, instances), instances_lib.keys(instances)
  runner = backend_c.Runner(cfg, segment=0.1, parts=1)
  fields = ("time", "qpos", "qvel", "ctrl", "site_xpos", "qfrc_bias")
  fresh = runner.batch(worlds)
  start = {f: np.array(fresh.bind(f)) for f in fields}
  assert np.any(start["qpos"] != 0.0) and np.any(start["site_xpos"] != 0.0)
  p = params.make("self-tuning", **PARAMS)
  met, _ = runner.run(worlds, p, keys, c_batch=fresh)
  assert not np.array_equal(np.array(fresh.bind("qpos")), start["qpos"])  # it moved
  fresh.bind("ctrl")[:] = 3.0
  backend_c.reset_to_start(fresh, worlds.qpos0, worlds.ctrl0)
  for f in fields:
    np.testing.assert_array_equal(np.array(fresh.bind(f)), start[f], err_msg=f)
  again, _ = runner.run(worlds, p, keys, c_batch=fresh)
  for k in met:
    np.testing.assert_array_equal(np.asarray(again[k]), np.asarray(met[k]), err_msg=k)
