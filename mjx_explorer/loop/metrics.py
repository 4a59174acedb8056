"""Per-instance metrics, accumulated in the rollout without a trace (Sec. IV-B).

CT (completion time), ED (exploration distance: the length of the actual planar path),
average and peak interaction force (estimated, as the planner saw it, and true, from the
contact solution), max tracking error dx_max = max ||x_d - x||, time in each FSM mode
(``t_<key>`` of ``planning.modes``), number of bounces, and the outcome: success (the peg
passed the exit), error (the FSM aborted above f_abort) or timeout. Averages run over the
steps before the outcome.

Two readings of the paper's "average interaction force" beside its F_avg (the planar
estimate's norm averaged over the whole trial, frozen; docs/FIDELITY.md): ``f_avg_3d``, the
full 3-D estimate's norm over the trial (H2), and ``f_avg_contact``, the planar estimate's
norm averaged over the steps in contact only, those whose true planar contact force exceeds
``CONTACT_N`` (H14), with ``contact_share`` the fraction of steps in contact.

Soft metrics (``SoftMetrics``, the objective of ``jax.grad`` through the soft planner): with
the gates of ``planning.logic.Soft``, survival S_t = prod (1 - p_exit) of "not yet past the
exit" and A_t = prod (1 - g(|F| > f_abort)) of "not aborted";
  CT = dt sum_t S_t (the horizon if the exit is never passed),
  F_avg = sum_t S_t A_t |F_t| / sum_t S_t A_t,  ED = sum_t S_t A_t ||x_t - x_{t-1}||,
  success = sum_t S_{t-1} A_t p_exit,t.
At T -> 0 they are ``objective_metrics`` of the exact accumulator (CT, F_avg, ED, success).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer import pytree
from mjx_explorer.control.impedance import safe_norm
from mjx_explorer.planning import logic as logic_lib
from mjx_explorer.planning import modes as modes_lib

CONTACT_N = 0.5  # N: a step is "in contact" above this true planar contact force (H14; a
# choice: above MuJoCo's grazing contacts of a few mN, below the 5 N force threshold)

OUTCOMES = ("success", "error", "timeout")
SUCCESS, ERROR, TIMEOUT = 0, 1, 2

X_SCALE = 0.001
"""Distance scale of the exit gate of the soft metrics, m."""


def past_exit(world: Any, x: jax.Array, logic: Any = logic_lib.HARD) -> Any:
  """Whether the planar position ``x`` (2,), m, is past the exit line of ``world``: along
  the exit direction beyond the exit point and within 4 half-widths across it (soft: the
  product of the two gates on the scale ``X_SCALE``)."""
  rel = x - world.exit
  along = rel @ world.exit_dir
  if x.shape[-1] == 3:  # a 3-D maze (static): the distance from the exit's axis
    across = safe_norm(rel - along * world.exit_dir)
  else:
    across = rel @ jnp.array([-world.exit_dir[1], world.exit_dir[0]])
  return logic.and_(logic.pos(along, X_SCALE),
                    logic.lt(jnp.abs(across), 4.0 * world.exit_halfwidth, X_SCALE))


@pytree.dataclass
class Accumulator:
  """Running sums of one instance (all jax scalars or small arrays)."""

  done: jax.Array          # bool: outcome reached; nothing accumulates after
  outcome: jax.Array       # int32: SUCCESS, ERROR or TIMEOUT (until done)
  steps: jax.Array         # int32: control steps before the outcome
  path: jax.Array          # m: planar path length of the tcp
  f_est_sum: jax.Array     # N s / dt: sum of ||F_ext estimate|| (planar: the paper's F_avg)
  f_est3_sum: jax.Array    # N s / dt: sum of the 3-D estimate's norm (ledger H2; not the paper's)
  f_true_sum: jax.Array
  f_contact_sum: jax.Array  # N s / dt: sum of ||F_ext estimate|| over steps in contact (H14)
  contact_steps: jax.Array  # int32: steps whose true planar contact force exceeds CONTACT_N
  f_est_peak: jax.Array
  f_true_peak: jax.Array
  dx_max: jax.Array        # m
  mode_steps: jax.Array    # (N_MODES,) int32: steps in each FSM mode (``planning.modes``)
  x_last: jax.Array        # (2,) last tcp position (planar)
  energy: "EnergyAcc | None" = None  # the passivity observer (``update_energy``)


@pytree.dataclass
class EnergyAcc:
  """Running energy sums of one instance, J (``control.energy``; beyond the paper).

  Attributes:
    injected: sum of the positive injections 1/2 e^T (K_t - K_t-1) e of the stiffness used.
    wanted: the same for the stiffness the self-tuning unit asked for (before the tank).
    dissipated: sum of dt e_dot^T D e_dot. port: contact port work sum dt F_ext . x_dot.
    drive: set-point work. observer: the passivity observer, sum (dissipated - injected)
      (the energy the controller has absorbed net; < 0: it has produced energy).
    observer_min: its lowest value (<= 0). nonpassive: steps whose injection exceeded their
      dissipation (int32). limited: steps where the tank scaled the change of K (int32).
    tank_low: the lowest tank level, J.
  """

  injected: jax.Array
  wanted: jax.Array
  dissipated: jax.Array
  port: jax.Array
  drive: jax.Array
  observer: jax.Array
  observer_min: jax.Array
  nonpassive: jax.Array
  limited: jax.Array
  tank_low: jax.Array


def init(x0: jax.Array, dim: int = 2) -> Accumulator:
  """The accumulator before the first step at the start pose ``x0`` (3,), m; ``dim``: the
  planner's vector size (2 planar, 3 in a 3-D maze), the size of the positions it sums."""
  z = jnp.zeros((), jnp.float32)
  zi = jnp.zeros((), jnp.int32)
  return Accumulator(
      done=jnp.zeros((), bool), outcome=jnp.asarray(TIMEOUT, jnp.int32),
      steps=jnp.zeros((), jnp.int32), path=z, f_est_sum=z, f_est3_sum=z, f_true_sum=z,
      f_contact_sum=z, contact_steps=zi, f_est_peak=z,
      f_true_peak=z, dx_max=z, mode_steps=jnp.zeros(modes_lib.N_MODES, jnp.int32), x_last=x0[:dim],
      energy=EnergyAcc(injected=z, wanted=z, dissipated=z, port=z, drive=z, observer=z,
                       observer_min=z, nonpassive=zi, limited=zi,
                       tank_low=jnp.full((), jnp.inf, jnp.float32)))


def update(acc: Accumulator, x: jax.Array, x_des: jax.Array, f_est: jax.Array,
           f_true: jax.Array, mode: jax.Array, success: jax.Array, error: jax.Array,
           timeout: jax.Array, f_est3: jax.Array | None = None) -> Accumulator:
  """Adds one control step (x, x_des, forces planar (2,)) unless the outcome is reached.

  ``success`` and ``error`` end the episode with that outcome; ``timeout`` (time is up)
  ends it as a timeout. The step that reaches the outcome is not counted. ``f_est3``: the
  full 3-D estimate (3,), N, whose norm feeds ``f_avg_3d`` (docs/FIDELITY.md, H2: another
  reading of F_avg, never the paper's planar one); None counts the planar estimate.
  """
  live = ~(acc.done | success | error | timeout)
  w = live.astype(jnp.float32)
  fe, ft = jnp.linalg.norm(f_est), jnp.linalg.norm(f_true)
  step_len = jnp.linalg.norm(x - acc.x_last)
  outcome = jnp.where(success, SUCCESS, jnp.where(error, ERROR, TIMEOUT)).astype(jnp.int32)
  ended = ~acc.done & (success | error)
  return Accumulator(
      done=acc.done | success | error | timeout,
      outcome=jnp.where(ended, outcome, acc.outcome),
      steps=acc.steps + live.astype(jnp.int32),
      path=acc.path + w * step_len,
      f_est_sum=acc.f_est_sum + w * fe,
      f_est3_sum=acc.f_est3_sum + w * (fe if f_est3 is None else jnp.linalg.norm(f_est3)),
      f_true_sum=acc.f_true_sum + w * ft,
      f_contact_sum=acc.f_contact_sum + jnp.where(ft > CONTACT_N, w * fe, 0.0),
      contact_steps=acc.contact_steps + (live & (ft > CONTACT_N)).astype(jnp.int32),
      f_est_peak=jnp.where(live, jnp.maximum(acc.f_est_peak, fe), acc.f_est_peak),
      f_true_peak=jnp.where(live, jnp.maximum(acc.f_true_peak, ft), acc.f_true_peak),
      dx_max=jnp.where(live, jnp.maximum(acc.dx_max, jnp.linalg.norm(x_des - x)), acc.dx_max),
      mode_steps=acc.mode_steps + live * jax.nn.one_hot(mode, modes_lib.N_MODES,
                                                        dtype=jnp.int32),
      x_last=jnp.where(live, x, acc.x_last), energy=acc.energy)


def update_energy(acc: Accumulator, led: Any) -> Accumulator:
  """Adds one step's ``control.energy.Ledger`` to the passivity observer, unless the outcome
  is reached (``acc`` already updated by ``update`` for this step)."""
  e, live = acc.energy, ~acc.done
  w = live.astype(jnp.float32)
  observer = e.observer + w * (led.diss - led.inj)
  return acc.replace(energy=EnergyAcc(
      injected=e.injected + w * jnp.maximum(led.inj, 0.0),
      wanted=e.wanted + w * jnp.maximum(led.inj_wanted, 0.0),
      dissipated=e.dissipated + w * led.diss, port=e.port + w * led.env,
      drive=e.drive + w * led.drive, observer=observer,
      observer_min=jnp.minimum(e.observer_min, observer),
      nonpassive=e.nonpassive + (live & (led.inj > led.diss)).astype(jnp.int32),
      limited=e.limited + (live & led.limited).astype(jnp.int32),
      tank_low=jnp.where(live, jnp.minimum(e.tank_low, led.tank), e.tank_low)))


def summarize(acc: Accumulator, n_bounces, dt: float) -> dict[str, np.ndarray]:
  """Host-side metrics (numpy, batched or not): CT in s, ED in m, forces in N."""
  steps = np.maximum(np.asarray(acc.steps), 1)
  outcome = np.asarray(acc.outcome)
  mode_steps = np.asarray(acc.mode_steps)
  return {
      "outcome": outcome,
      "success": outcome == SUCCESS,
      "ct": np.where(outcome == SUCCESS, steps * dt, np.nan),
      "duration": steps * dt,
      "ed": np.asarray(acc.path),
      "f_avg": np.asarray(acc.f_est_sum) / steps,
      "f_avg_true": np.asarray(acc.f_true_sum) / steps,
      "f_avg_3d": np.asarray(acc.f_est3_sum) / steps,
      "f_avg_contact": np.asarray(acc.f_contact_sum) / np.maximum(np.asarray(acc.contact_steps), 1),
      "contact_share": np.asarray(acc.contact_steps) / steps,
      "f_peak": np.asarray(acc.f_est_peak),
      "f_peak_true": np.asarray(acc.f_true_peak),
      "dx_max": np.asarray(acc.dx_max),
      **{f"t_{mode.key}": mode_steps[..., i] * dt for i, mode in enumerate(modes_lib.MODES)},
      "n_bounces": np.asarray(n_bounces),
      "x_final": np.asarray(acc.x_last),
      **_energy_summary(acc.energy, steps),
  }


def _energy_summary(e: EnergyAcc, steps: np.ndarray) -> dict[str, np.ndarray]:
  """The passivity observer's metrics, J or shares of the steps before the outcome."""
  return {
      "e_injected": np.asarray(e.injected), "e_wanted": np.asarray(e.wanted),
      "e_dissipated": np.asarray(e.dissipated), "e_port": np.asarray(e.port),
      "e_drive": np.asarray(e.drive),
      "nonpassive_share": np.asarray(e.nonpassive) / steps,
      "po_deficit": 0.0 - np.asarray(e.observer_min),
      "limited_share": np.asarray(e.limited) / steps,
      "tank_low": np.asarray(e.tank_low),
  }


def objective_metrics(acc: Accumulator, dt: float, duration: float) -> dict[str, jax.Array]:
  """F_avg (N), CT (s: the horizon ``duration`` unless successful), ED (m) and success of
  the exact accumulator (traceable), the quantities an objective weighs."""
  success = acc.outcome == SUCCESS
  steps = jnp.maximum(acc.steps, 1)
  return {"f_avg": acc.f_est_sum / steps, "ct": jnp.where(success, acc.steps * dt, duration),
          "ed": acc.path, "success": success.astype(jnp.float32)}


@pytree.dataclass
class SoftMetrics:
  """Running soft metrics of one instance (see the module docstring).

  Attributes:
    survive: S_t, weight of "not yet past the exit". alive: A_t, weight of "not aborted".
    ct_steps: sum_t S_t (CT = ct_steps dt). weight: sum_t S_t A_t.
    f_sum: sum_t S_t A_t |F_t|, N. path: sum_t S_t A_t ||x_t - x_{t-1}||, m (ED).
    success: sum_t S_{t-1} A_t p_exit,t in [0, 1]. x_last: (2,) previous position, m.
  """

  survive: jax.Array
  alive: jax.Array
  ct_steps: jax.Array
  weight: jax.Array
  f_sum: jax.Array
  path: jax.Array
  success: jax.Array
  x_last: jax.Array


def soft_init(x0: jax.Array) -> SoftMetrics:
  """Soft metrics before the first step at the start pose ``x0`` (2 or 3,), m."""
  one, zero = jnp.ones((), jnp.float32), jnp.zeros((), jnp.float32)
  return SoftMetrics(survive=one, alive=one, ct_steps=zero, weight=zero, f_sum=zero,
                     path=zero, success=zero, x_last=jnp.asarray(x0[:2], jnp.float32))


def soft_update(acc: SoftMetrics, world: Any, x: jax.Array, f: jax.Array,
                params: params_lib.Params, temperature: Any) -> SoftMetrics:
  """Adds one control step: pose x (2,), m, and the force estimate the planner saw f (2,), N.

  As ``update``, the step that reaches the outcome is not counted.
  """
  lg = logic_lib.Soft(temperature)
  p_exit = past_exit(world, x, lg)
  alive = acc.alive * lg.not_(lg.gt(safe_norm(f), params.f_abort, logic_lib.F_SCALE))
  survive = acc.survive * (1.0 - p_exit)
  live = survive * alive
  return SoftMetrics(
      survive=survive, alive=alive, ct_steps=acc.ct_steps + survive,
      weight=acc.weight + live, f_sum=acc.f_sum + live * safe_norm(f),
      path=acc.path + live * safe_norm(x - acc.x_last),
      success=acc.success + acc.survive * alive * p_exit, x_last=x)


def soft_summary(acc: SoftMetrics, dt: float) -> dict[str, jax.Array]:
  """CT (s), F_avg (N), ED (m), success (-) of a finished soft rollout (traceable)."""
  return {"ct": acc.ct_steps * dt, "f_avg": acc.f_sum / jnp.maximum(acc.weight, 1.0),
          "ed": acc.path, "success": acc.success}
