"""Interaction planner (Algorithms 1-2) and its finite state machine (Sec. III-C, Eq. 18).

Written once over a logic (``planning.logic``): ``Hard``, the paper's exact tests, or
``Soft``, sigmoid gates of temperature T with mode weights, for ``jax.grad``; the logic is
the one of the state (``state.init(..., temperature=T)`` starts a soft planner). The planner
works on D-vectors: ``x`` is the actual position (D,), m, ``f`` the sensed external force
estimate F_ext (D,), N, ``dt`` the control period, s (0.001 at 1 kHz). D = 2 on a planar
maze, the (x, y) plane of the paper (z and F_z dropped), D = 3 in a 3-D maze
(``world.maze3d``), where Algorithm 2's scaling factors (alpha, beta) become (alpha, beta,
gamma), gamma = sign(F_hat_z) (1 - |r_hat_z|), and r_nd, Eq. 18's ||x - x_{t-h}|| and |F|
are 3-D (docs/MAZES_3D.md). The code is written once for both: D is the static size of the
state's arrays (``state.init``), so a planar maze compiles to the planar arithmetic. Every
function is single-instance and pure; callers ``vmap``/``jit``.

Readings where the paper is silent (kept literal otherwise):
  * The first exploration direction is the maze heading.
  * Algorithm 1's detector flags both reset when |F| < F_th_low (the contact has ended), so
    the next contact can change the direction again; r_nd is only used when it is fresh.
  * Bouncing's (alpha, beta) are computed once, on entering Bouncing, from
    r_trend = x_t - x_{t-m} and the force at that step; they stay fixed while Bouncing
    (Algorithm 2 puts them under "Initialization"), and Eq. 18 is tested in Exploration
    only. This is ``Params.reading`` 0, the reference. The paper does not say whether a
    robot that is stuck again while Bouncing is "trapped" anew, nor whether r_trend,
    which it says is "updated" every m steps, changes (alpha, beta) while Bouncing; the
    two other readings are kept for sensitivity studies (docs/REPRODUCTION.md):
    ``reading`` 1 ("re-entry") also tests Eq. 18 while Bouncing (in_mode >= h steps in
    Bouncing), and a stuck robot enters Bouncing again: (alpha, beta) from that step's
    r_trend and force, n_bounces += 1, the window restarts; ``reading`` 2 ("every step")
    recomputes (alpha, beta) from the current r_trend and force at every step of
    Bouncing.
  * "After the interaction forces decrease" reads |F| < F_th_low; Exploration then resumes
    along normalise(alpha, beta) with both detector flags reset.
  * Error (|F| > f_abort) is absorbing and holds x_d.
  * The stuck window of Eq. 18 counts only time spent in the current mode since it was last
    entered: a robot that just left Bouncing needs h fresh steps before it can be stuck
    again. Without this, the positions of the stuck period before the bounce make every
    step after it "stuck", and the FSM chatters through one-step bounces, each picking a
    new direction from a near-zero force (seen with the Panda at an L corner).
  * Thresholds: detection at |F| >= F_th (Alg. 1 uses >=); back to Exploration at |F| < f_low
    (exactly f_low stays Bouncing); Error at |F| > f_abort (exactly f_abort is no error);
    stuck at ||x - x_{t-h}|| < R_th (exactly R_th is not stuck).
  * ``step`` evaluates the guards with the history of PAST positions (x_{t-1}, ...) and applies
    the update of the mode it ends in (so the step that enters Bouncing already moves along
    the bounce direction). It records x into the ring buffer first (``state.record``).

Under ``Soft`` the transitions move mode mass (``transition``); "set when entering" moves a
memory towards the new value by the share of the mass that entered, so the entry trend and
force of Bouncing are averages and (alpha, beta) is recomputed from them: averaging the
force, not (alpha, beta), keeps a head-on contact bouncing (there F_hat_y is sensor noise,
whose sign the exact planner takes at one step; an average of signs would be ~0).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from mjx_explorer import params as params_lib
from mjx_explorer import pytree
from mjx_explorer.safe_math import safe_norm, safe_normalise
from mjx_explorer.planning import logic as logic_lib
from mjx_explorer.planning import modes
from mjx_explorer.planning.logic import F_SCALE, R_SCALE, RND_LOG_SCALE
from mjx_explorer.planning.state import (  # noqa: F401  (the planner's names, re-exported)
    BOUNCE, ERROR, EXPLORE, MODE_NAMES, PlannerState, init, past, push, record, tick)

_MIN_R_ND = 1e-6
"""Below this ||r_high - r_low|| (m) Algorithm 1 keeps the previous direction (no 0/0)."""


def exploration(state: PlannerState, x: jax.Array, f: jax.Array, params: params_lib.Params,
                dt: Any) -> PlannerState:
  """One control-loop pass of the Exploration algorithm (Algorithm 1).

  r_low = x when |F| >= F_th_low first; then r_high = x when |F| >= F_th_high (possibly the
  same step) and r_hat_nd = (r_high - r_low) / ||r_high - r_low|| (lines 10-11) replaces the
  direction unless ||r_nd|| < 1e-6 m; x_d,t = x_d,t-1 + r_hat_nd v_constE dT (lines 12-13).
  Reading: both flags reset when |F| < F_th_low (the contact ended), so a later contact can
  turn the direction again. Soft: the poses are averages over the detection weights (the
  first detection, however faint, replaces a stale pose); the 1 um guard is a gate on a log
  scale (a hard guard makes the objective jump where ||r_nd|| crosses it).
  """
  lg = logic_lib.of(state)
  f_norm = safe_norm(f)
  armed = lg.not_(state.high_detected)
  g_low = lg.ge(f_norm, params.f_low, F_SCALE)
  low_hit = lg.and_(armed, lg.not_(state.low_detected), g_low)
  low_detected = lg.or_(state.low_detected, low_hit)
  r_low = lg.latch(state.r_low, x, lg.share(low_hit, low_detected))
  high_hit = lg.and_(armed, low_detected, lg.ge(f_norm, params.f_high, F_SCALE))
  high_detected = lg.or_(state.high_detected, high_hit)
  r_high = lg.latch(state.r_high, x, lg.share(high_hit, high_detected))
  r_nd = r_high - r_low
  turn = lg.and_(high_hit, lg.ge_log(safe_norm(r_nd), _MIN_R_ND, RND_LOG_SCALE))
  direction = lg.steer(state.direction, safe_normalise(r_nd, state.direction), turn)
  return state.replace(
      x_des=state.x_des + direction * params.v_explore * dt, direction=direction,
      low_detected=lg.and_(low_detected, g_low), high_detected=lg.and_(high_detected, g_low),
      r_low=r_low, r_high=r_high)


def bounce_direction(r_trend: jax.Array, f: jax.Array) -> jax.Array:
  """Scaling factors (alpha, beta) (2,), or (alpha, beta, gamma) (3,) in a 3-D maze, each in
  [-1, 1] (Algorithm 2 initialisation, lines 1-12; gamma: docs/MAZES_3D.md).

  phi(x) is the angle between (F_hat_x, 0) and r_hat_trend, so |cos phi(x)| = |r_hat_x| and
  alpha = sign(F_hat_x) (1 - |r_hat_x|) (lines 5-8); beta likewise with y (lines 9-12): large
  when the trend is perpendicular to that axis. Zero norms: r_trend = 0 gives r_hat = 0 and
  (alpha, beta) = sign(F) (move along the force, away from the contact); f = 0 gives (0, 0)
  (no force, no bounce); a zero force component gives a zero factor (sign(0) = 0). The sign
  stays exact under both logics. In 3-D, gamma = sign(F_hat_z) (1 - |r_hat_z|), the same
  rule on the third axis, with F_hat and r_hat normalised over all three components: the
  planar factors are the z-free case (F_z = 0 and r_z = 0 give gamma = 0 and the 2-D hats).

  Args:
    r_trend: (D,) motion trend x_t - x_{t-m}, m.
    f: (D,) sensed external force F_ext, N.
  """
  zero = jnp.zeros(f.shape[-1], jnp.float32)
  f_hat = safe_normalise(f, zero)
  r_hat = safe_normalise(r_trend, zero)
  return jnp.sign(f_hat) * (1.0 - jnp.abs(r_hat))


def alpha_beta(state: PlannerState) -> jax.Array:
  """(alpha, beta) (2,) of the last entry into Bouncing: ``bounce_dir`` under the exact
  logic; under the soft one bounce_direction(bounce_trend, bounce_force), computed where it
  is used (its stored ``bounce_dir`` is not kept: one more carried value would change XLA's
  fusion, and so the gradient's bits, of the former relaxed planner)."""
  if logic_lib.of(state).soft:
    return bounce_direction(state.bounce_trend, state.bounce_force)
  return state.bounce_dir


def bouncing(state: PlannerState, x: jax.Array, f: jax.Array, params: params_lib.Params,
             dt: Any) -> PlannerState:
  """One control-loop pass of Bouncing (Algorithm 2, lines 13-15).

  x_d,t = x_d,t-1 + (alpha, beta) v_constB dT, (alpha, beta) fixed on entering Bouncing.
  """
  del x, f  # Algorithm 2's loop only uses (alpha, beta), fixed on entering.
  return state.replace(x_des=state.x_des + alpha_beta(state) * params.v_bounce * dt)


def hold(state: PlannerState, x: jax.Array, f: jax.Array, params: params_lib.Params,
         dt: Any) -> PlannerState:
  """Error: the task is aborted and x_d is held."""
  del x, f, params, dt
  return state


def stuck(state: PlannerState, x: jax.Array, params: params_lib.Params, age: Any) -> Any:
  """Stuck test of the FSM (Eq. 18): Delta d = ||x - x_{t-h}|| < R_th, a ``Cond``.

  Only with a full window: ``age`` >= h steps in the current mode (see the module
  docstring); soft: the gate on the mean age of the mass tested.
  """
  lg = logic_lib.of(state)
  moved = safe_norm(x - past(state, x, logic_lib.steps(params.h)))
  return lg.and_(lg.window(age, params.h), lg.lt(moved, params.r_th, R_SCALE))


def is_stuck(state: PlannerState, x: jax.Array, params: params_lib.Params) -> Any:
  """``stuck`` with the window of the current mode (Exploration's under ``Soft``)."""
  return stuck(state, x, params, state.in_mode)


@pytree.dataclass
class Moves:
  """The masses that moved in one ``transition`` (bools under ``Hard``, weights under ``Soft``).

  Attributes:
    to_bounce: entered Bouncing (from Exploration, or again: ``reading`` 1).
    to_explore: left Bouncing for Exploration.
    weights: (3,) the new masses of Exploration, Bouncing, Error.
  """

  to_bounce: Any
  to_explore: Any
  weights: Any


def transition(state: PlannerState, x: jax.Array, f: jax.Array, params: params_lib.Params,
               release: Any = None, reenter: Any = False, renew: Any = False,
               resume: jax.Array | None = None) -> tuple[PlannerState, Moves]:
  """The FSM's transition block, shared by the planners (``step``, ``planning.robust``).

  With survive = not(|F| > f_abort) and the masses E, B, R of the modes:
    E -> B: E survive stuck (Eq. 18, window in_mode);
    B -> B again (``reenter``): B survive not(release) stuck (window of the Bouncing mass);
    B -> E: B survive ``release`` (default |F| < F_th_low);  E, B -> R: not survive; R is
    absorbing.
  On entering Bouncing (and, with ``renew``, in every step of it) the trend x_t - x_{t-m}
  and the force are latched and (alpha, beta) = bounce_direction(trend, force); on leaving
  it Exploration resumes along ``resume`` (default normalise(alpha, beta)) with the
  detector flags reset; n_bounces counts the entries; the window of the mode restarts.
  Soft: the masses are renormalised, the memories move by the share that switched.

  Args:
    state: planner state (x recorded). x: (2,) position, m. f: (2,) sensed force, N.
    params: ``Params``. release: the ``Cond`` of leaving Bouncing, or None (the paper's).
    reenter, renew: bool flags of ``reading`` 1 and 2 (traced, or a static False, which
      traces nothing: ``logic.Soft.readings``).
    resume: (2,) unit direction Exploration resumes along, or None.
  """
  lg = logic_lib.of(state)
  f_norm = safe_norm(f)
  e, b, r = lg.masses(state)
  p_err = lg.gt(f_norm, params.f_abort, F_SCALE)
  stuck_e = stuck(state, x, params, state.in_mode)
  if release is None:
    release = lg.lt(f_norm, params.f_low, F_SCALE)
  survive = lg.not_(p_err)
  stay_e = lg.and_(e, survive, lg.not_(stuck_e))
  enter = lg.and_(e, survive, stuck_e)
  stay_b = lg.and_(b, survive, lg.not_(release))
  to_explore = lg.and_(b, survive, release)
  to_bounce = enter
  if reenter is not False:  # a static False (soft reading 0, robust) traces nothing
    again = lg.and_(stay_b, stuck(state, x, params, lg.bounce_age(state)), lg.flag(reenter))
    stay_b = lg.less(stay_b, again)
    to_bounce = lg.or_(enter, again)
  mode, w = lg.modes(lg.or_(stay_e, to_explore), lg.or_(stay_b, to_bounce),
                     lg.or_(r, lg.and_(lg.or_(e, b), p_err)))
  state = lg.ages(state, (stay_e, stay_b, r), w)
  entering = lg.share(to_bounce, w[BOUNCE])
  if renew is not False:
    entering = lg.where(lg.flag(renew), lg.share(w[BOUNCE], w[BOUNCE]), entering)
  r_trend = x - past(state, x, params.m)
  trend = lg.latch(state.bounce_trend, r_trend, entering)
  force = lg.latch(state.bounce_force, f, entering)
  if resume is None:
    resume = safe_normalise(alpha_beta(state), state.direction)
  bounce_dir = state.bounce_dir  # soft: not kept (``alpha_beta``)
  if not lg.soft:
    bounce_dir = lg.latch(state.bounce_dir, bounce_direction(r_trend, f), entering)
  state = lg.weigh(state, w).replace(
      mode=mode, bounce_trend=trend, bounce_force=force, bounce_dir=bounce_dir,
      direction=lg.steer(state.direction, resume, to_explore),
      low_detected=lg.and_(state.low_detected, lg.not_(to_explore)),
      high_detected=lg.and_(state.high_detected, lg.not_(to_explore)),
      n_bounces=lg.count(state.n_bounces, to_bounce))
  return state, Moves(to_bounce=to_bounce, to_explore=to_explore, weights=w)


def step(state: PlannerState, x: jax.Array, f: jax.Array, params: params_lib.Params,
         dt: Any, slot: Any = None) -> PlannerState:
  """One control-loop pass of the planner FSM (Sec. III-C, Eq. 18; Algorithms 1-2).

  Transitions (``transition``), evaluated on (x, f) with the history of past positions:
    Exploration -> Bouncing if stuck (Eq. 18): (alpha, beta) = bounce_direction(x - x_{t-m}, f)
      computed once, n_bounces += 1 (``reading`` 1: Bouncing -> Bouncing likewise, unless
      the force has fallen; ``reading`` 2: (alpha, beta) recomputed every Bouncing step);
    Bouncing -> Exploration if |F| < F_th_low: direction = normalise(alpha, beta) (kept if
      zero), detector flags reset;
    any -> Error if |F| > f_abort; Error is absorbing.
  Then the update of the mode it ends in (Alg. 1, Alg. 2 loop or hold; soft: their
  weighted sum). x is recorded into the history at the start (a slot the guards do not
  read) and count advances at the end.

  Args:
    state: planner state. x: (2,) actual position, m. f: (2,) sensed force, N.
    params: ``Params`` (f_low, f_high, f_abort, r_th, h, m, v_explore, v_bounce, reading).
    dt: control period, s.
    slot: the ring-buffer slot shared by the batch, or None (see ``state.record``).
  """
  lg = logic_lib.of(state)
  # Recording first makes every read of the buffer below follow its only write, so XLA
  # updates it in place; recording last made it copy the (L + 1, 2) buffer twice per step.
  state = record(state, x, slot)
  reenter, renew = lg.readings(params)
  state, moves = transition(state, x, f, params, reenter=reenter, renew=renew)
  updates = modes.ordered(explore=exploration, bounce=bouncing, error=hold)
  state = lg.branches(updates, state, moves.weights, x, f, params, dt)
  return tick(state)
