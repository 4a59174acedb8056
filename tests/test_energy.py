"""Energy bookkeeping, passivity observer and energy tank (control/energy.py, issue 18).

One compiled peg rollout (module fixture, about 30 s of one CPU core) of lanes headed into
the side wall of l_corner with short stuck windows, so that the peg presses, the FSM
bounces and the stiff axis swings onto the tracking error: lane 0 the paper's unit (tank 0),
lane 1 the same with a tank too large to ever limit, lanes 2-7 small tanks of randomised
size, share and floor. Every step is recorded (``trace_every`` = 1).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import params
from mjx_explorer.control import energy
from mjx_explorer.control import impedance
from mjx_explorer.loop import rollout
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import robot
from mjx_explorer.world import scene

# One xdist worker runs this module: its module-scoped fixture is built once (README).
pytestmark = pytest.mark.xdist_group(__name__)

DURATION = 1.5
N_RANDOM = 6


def _observe(state, row):
  """What the tests read of each step: the state after it and the step's row."""
  return {"qvel": state.d.qvel[:3], "x": row.x, "x_des": row.x_des, "k": state.energy.k,
          "tank": state.energy.tank, "basis": state.basis, "e": state.acc.energy,
          "done": state.acc.done}


def _lanes():
  rng = np.random.default_rng(18)
  base = dict(h=120.0, m=300.0, noise_std=0.1)
  ps = [params.make("self-tuning", **base),
        params.make("self-tuning", tank=1.0, tank_init=1e6, tank_min=0.0, tank_max=1e6, **base)]
  for _ in range(N_RANDOM):
    t_min = float(rng.uniform(0.0, 2e-4))
    t_max = t_min + float(rng.uniform(1e-5, 2e-4))
    ps.append(params.make("self-tuning", tank=1.0, tank_min=t_min, tank_max=t_max,
                          tank_init=float(rng.uniform(t_min, t_max)),
                          tank_share=float(rng.uniform(0.0, 1.0)), **base))
  return ps


@pytest.fixture(scope="module")
def run():
  ps = _lanes()
  # Lanes 0 and 1 share their instance (the bitwise comparison); the others vary it.
  insts = [instances_lib.Instance("l_corner", heading=-90.0 + 6.0 * (j % 4), seed=j % 4)
           for j in [0] + list(range(len(ps) - 1))]
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for(insts, robot="peg"),
                              duration=DURATION, trace_every=1)
  worlds, keys = instances_lib.worlds(cfg.scene, insts), instances_lib.keys(insts)
  m = scene.put_model(cfg.scene)
  stacked = params.stack(ps)
  res = jax.jit(lambda w, p, k: rollout.advance(
      cfg, m, w, p, rollout.init_batch(cfg, m, w, k), cfg.n_steps, observe=_observe))(
          worlds, stacked, keys)
  tr = jax.tree_util.tree_map(lambda a: np.asarray(a, np.float64), res.trace)
  z0 = np.asarray(worlds.x0)[:, 2]
  return cfg, ps, tr, z0, rollout.metrics(cfg, res), np.asarray(res.state.d.qpos)


def _ledger_sum(e):
  """Running sum of env + drive - diss + inj (= port + drive - observer)."""
  return e.port + e.drive - e.observer


def test_energy_balance_holds_up_to_the_bounded_discretisation_term(run):
  """Storage change = port work + set-point work - dissipation + injection + R, step by step.

  H_s = 1/2 m |v_s|^2 + 1/2 e_s^T K_s e_s from the MJX state (v_s the true velocity, e_s the
  error the controller used); R, computed from the trace in float64, is the O(dt^2) term of
  semi-implicit Euler and of the loop's one-period sensing latency (``energy`` module
  docstring), within its bound and small against the dissipated energy."""
  cfg, ps, tr, z0, _, _ = run
  dt, mass = cfg.dt, robot.FLOATING_PEG_MASS
  for lane in range(len(ps)):
    p = ps[lane]
    assert not tr["done"][:, lane].any()  # the accumulators saw every step
    x = tr["x"][:, lane]        # what the controller saw: x_{s-1} (site_xpos of the last step)
    v = np.concatenate([np.zeros((1, 3)), tr["qvel"][:-1, lane]])  # v_s = J qvel (from rest)
    x_des = np.concatenate([tr["x_des"][:, lane], np.full((len(x), 1), z0[lane])], axis=1)
    e = x_des - x
    k = tr["k"][:, lane]
    h = 0.5 * mass * np.sum(v ** 2, 1) + 0.5 * np.einsum("ti,tij,tj->t", e, k, e)
    e_dot = np.diff(np.concatenate([x[:1], x_des]), axis=0) / dt - v
    u = tr["basis"][:, lane]                   # D = U diag(2 zeta sqrt(k)) U^T (Eq. 10, 12)
    sigma_d = 2.0 * float(p.zeta) * np.sqrt([float(p.k_max), float(p.k_min), float(p.k_min)])
    d = np.einsum("tij,j,tkj->tik", u, sigma_d, u)
    f_c = (np.einsum("tij,tj->ti", k, e) + np.einsum("tij,tj->ti", d, e_dot))[:-1]  # Eq. 3
    dv, de = np.diff(v, axis=0), np.diff(e, axis=0)
    r = (dt * np.sum(f_c * dv, 1) - 0.5 * mass * np.sum(dv ** 2, 1)
         + 0.5 * np.einsum("ti,tij,tj->t", de, k[:-1], de))
    bound = (dt * np.linalg.norm(f_c, axis=1) * np.linalg.norm(dv, axis=1)
             + 0.5 * mass * np.sum(dv ** 2, 1) + 0.5 * float(p.k_max) * np.sum(de ** 2, 1))
    assert np.all(np.abs(r) <= bound + 1e-15)
    e_acc = energy_sums(tr, lane)
    ledger = _ledger_sum(e_acc)
    sum_r = np.concatenate([[0.0], np.cumsum(r)])
    scale = e_acc.dissipated[-1] + np.abs(e_acc.port).max() + np.abs(e_acc.drive).max()
    # float32 running sums over 1500 steps: a rounding tolerance of 1e-4 of the magnitudes.
    np.testing.assert_allclose(h - h[0], ledger + sum_r, rtol=0, atol=1e-4 * scale + 1e-9)
    assert abs(sum_r[-1]) <= 0.02 * e_acc.dissipated[-1]
    assert e_acc.dissipated[-1] > 0 and np.abs(e_acc.port).max() > 1e-4  # it touched the wall


class _Sums:
  def __init__(self, e, lane):
    for name in ("injected", "wanted", "dissipated", "port", "drive", "observer"):
      setattr(self, name, np.asarray(getattr(e, name))[:, lane])


def energy_sums(tr, lane):
  return _Sums(tr["e"], lane)


def test_tank_off_uses_the_self_tuning_stiffness_bitwise(run):
  """tank = 0: every step's K is Eq. 11's U diag(k_max, k_min, k_min) U^T itself, and a tank
  that never limits (lane 1) leaves the trajectory and every metric but the tank's bitwise
  equal (the rollout against the code before the tank is tests/test_regression.py)."""
  cfg, ps, tr, _, met, qpos = run
  p = ps[0]
  for t in (0, 100, 700, len(tr["k"]) - 1):
    k_paper = impedance.stiffness_damping(jnp.asarray(tr["basis"][t, 0], jnp.float32),
                                          p.k_max, p.k_min, p.zeta)[0]
    np.testing.assert_array_equal(np.asarray(k_paper, np.float64), tr["k"][t, 0])
  np.testing.assert_array_equal(qpos[0], qpos[1])
  np.testing.assert_array_equal(tr["x"][:, 0], tr["x"][:, 1])
  for name, v in met.items():
    if name not in ("tank_low",):
      np.testing.assert_array_equal(v[0], v[1], err_msg=name)
  assert met["e_injected"][0] > 0 and met["nonpassive_share"][0] > 0  # the paper's unit injects
  assert met["limited_share"][0] == 0 and met["limited_share"][1] == 0


def test_tank_never_goes_below_its_minimum(run):
  """Randomised small tanks: in every step the level is >= tank_min, and an independent
  float64 ledger of the stiffness actually used (1/2 e^T (K_t - K_t-1) e from the trace)
  agrees with it; the tank really limited K, which cut the injected energy."""
  cfg, ps, tr, z0, met, qpos = run
  for lane in range(2, len(ps)):
    p = ps[lane]
    tank = tr["tank"][:, lane]
    assert np.all(tank >= float(p.tank_min)), lane
    x_des = np.concatenate([tr["x_des"][:, lane], np.full((len(tank), 1), z0[lane])], axis=1)
    e = x_des - tr["x"][:, lane]
    k = tr["k"][:, lane]
    k_prev = np.concatenate([k[:1], k[:-1]])  # the first step's K is the unit's own
    inj = 0.5 * np.einsum("ti,tij,tj->t", e, k - k_prev, e)
    diss = np.diff(np.concatenate([[0.0], energy_sums(tr, lane).dissipated]))
    level, lows = float(p.tank_init), []
    for t in range(len(tank)):
      level = min(level - inj[t] + float(p.tank_share) * diss[t], float(p.tank_max))
      lows.append(level)
    lows = np.array(lows)
    assert np.all(lows >= float(p.tank_min) - 1e-7)
    np.testing.assert_allclose(tank, lows, atol=1e-6)
    assert met["limited_share"][lane] > 0
    assert met["e_injected"][lane] < met["e_wanted"][lane]
  assert met["e_injected"][2:].max() < met["e_injected"][0]


def test_each_tank_field_changes_the_simulation(run):
  """tank on (a small tank) moves the peg differently from the paper's unit; the random
  lanes' tank_init, tank_min, tank_max and tank_share differ, and so do their paths."""
  _, ps, tr, _, met, qpos = run
  assert not np.array_equal(qpos[0], qpos[2])
  paths = {tuple(np.round(qpos[i], 9)) for i in range(2, len(ps))}
  assert len(paths) == len(ps) - 2
  for name in ("tank_init", "tank_min", "tank_max", "tank_share"):
    assert len({float(getattr(p, name)) for p in ps[2:]}) == len(ps) - 2


def test_single_step_numpy_oracle():
  """energy.step against NumPy: the tank pays the injection, blends K when it would fall
  below tank_min (exactly to tank_min), refills by the share of the last dissipation."""
  rng = np.random.default_rng(0)
  dt = 0.001
  for trial in range(20):
    a = rng.normal(size=(3, 3))
    k_prev = a @ a.T * 300.0
    b = rng.normal(size=(3, 3))
    k_new = b @ b.T * 300.0 + k_prev
    d = np.diag(rng.uniform(10, 60, 3))
    e, e_dot = rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.05
    tank0, diss0 = float(rng.uniform(0, 0.02)), float(rng.uniform(0, 1e-3))
    p = params.make("self-tuning", tank=float(trial % 2), tank_min=0.0, tank_init=0.0,
                    tank_max=0.05, tank_share=0.5)
    st = energy.EnergyState(k=jnp.asarray(k_prev, jnp.float32), f_spring=jnp.zeros(3),
                            damp_work=jnp.float32(0.0), diss=jnp.float32(diss0),
                            tank=jnp.float32(tank0))
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    k, new, led = energy.step(st, p, f32(k_new), f32(d), f32(e), f32(e_dot), f32(e * 0.1),
                              jnp.zeros(3), jnp.zeros(3), dt, False)
    inj = 0.5 * e @ (k_new - k_prev) @ e
    s = min(1.0, tank0 / inj) if (trial % 2 and inj > tank0) else 1.0
    np.testing.assert_allclose(np.asarray(k), k_prev + s * (k_new - k_prev), rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(float(led.inj), s * inj, rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(float(led.inj_wanted), inj, rtol=1e-4, atol=1e-9)
    level = max(tank0 - s * inj, 0.0) if trial % 2 else tank0 - inj
    np.testing.assert_allclose(float(new.tank), min(level + 0.5 * diss0, 0.05), atol=1e-7)
    np.testing.assert_allclose(float(new.diss), dt * e_dot @ d @ e_dot, rtol=1e-5)


@pytest.mark.parametrize("bad, msg", [
    (dict(tank_min=-0.1), "tank_min: must be >= 0"),
    (dict(tank_init=0.0, tank_min=0.05), "tank_min: 0.05 > tank_init 0"),
    (dict(tank_max=0.01, tank_init=0.05), "tank_init: 0.05 > tank_max 0.01"),
    (dict(tank_share=1.5), "tank_share: must be <= 1"),
    (dict(tank=2.0), "tank: must be 0 (off: the paper) or 1 (on)"),
])
def test_bad_tank_params_are_one_line(bad, msg):
  with pytest.raises(params.ParamsError, match=msg.replace("(", r"\(").replace(")", r"\)")):
    params.make("self-tuning", **bad)


@pytest.mark.parametrize("argv, field", [
    (["run", "--robot", "peg", "--set", "tank_min=-1"], "--set tank_min: must be >= 0"),
    (["run", "--robot", "peg", "--set", "tank=1", "--set", "tank_init=0.5"],
     "--set tank_init: 0.5 > tank_max 0.1"),
])
def test_cli_refuses_bad_tank_params_in_one_line(argv, field, capsys, tmp_path):
  from mjx_explorer import cli
  assert cli.main(argv + ["--out", str(tmp_path / "out")]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and field in err[0], err
  assert not (tmp_path / "out").exists()


def test_sweep_grid_over_tank_fields_is_checked_per_cell(tmp_path, capsys):
  from mjx_explorer import cli
  from pathlib import Path
  text = (Path(__file__).resolve().parents[1] / "examples" / "tank_cpu.toml").read_text()
  bad = tmp_path / "bad.toml"
  bad.write_text(text.replace("tank_share = [0.5, 0.0]", "tank_min = [0.0, 0.2]"))
  assert cli.main(["sweep", str(bad), "--out", str(tmp_path / "out")]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and "grid.tank_min" in err[0] and "tank_min: 0.2 > tank_init" in err[0]
  assert not (tmp_path / "out").exists()


def test_first_step_takes_the_units_stiffness_even_from_an_empty_tank():
  """The spring's initial storage is set-up, not injection: an empty tank (tank_max 0) still
  gives the robot Eq. 11's K at t = 0 (it then only blocks changes that inject)."""
  p = params.make("self-tuning", tank=1.0, tank_init=0.0, tank_min=0.0, tank_max=0.0)
  u = impedance.initial_basis(jnp.array([1.0, 0.0]))
  k_new, d = impedance.stiffness_damping(u, p.k_max, p.k_min, p.zeta)
  e = jnp.array([0.001, 0.002, 0.0])
  k, new, led = energy.step(energy.init(), p, k_new, d, e, jnp.zeros(3), jnp.zeros(3),
                            jnp.zeros(3), jnp.zeros(3), 0.001, True)
  np.testing.assert_array_equal(np.asarray(k), np.asarray(k_new))
  assert float(led.inj) == 0.0 and float(new.tank) == 0.0 and not bool(led.limited)
  k2, _, led2 = energy.step(new, p, 2.0 * k_new, d, e, jnp.zeros(3), jnp.zeros(3),
                            jnp.zeros(3), jnp.zeros(3), 0.001, False)
  np.testing.assert_allclose(np.asarray(k2), np.asarray(k_new), rtol=1e-6)  # blocked
  assert bool(led2.limited) and float(led2.inj) == 0.0
