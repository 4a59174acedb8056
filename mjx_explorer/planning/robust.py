"""Robust variant of the interaction planner: the paper's FSM with census-driven rules.

Same interface and ``Params`` as ``fsm.step`` (Algorithms 1-2 and the FSM of
Sec. III-C, Eq. 18), and still haptic only: the planner sees the actual planar position
``x`` (2,), m, its own past positions, and the sensed force estimate ``f`` (2,), N (the
force the environment applies to the peg, pointing away from the contact). The failure
census of the literal planner (``scripts/census.py``, docs/ROBUSTNESS.md; floating peg,
paper parameters) names the classes each rule answers:

  R0 no recoil turn (Exploration) -- "timeout: shuttling", "abort: after turning back".
     Hitting a wall head-on, the compliant peg is pushed back a fraction of a mm between
     the F_th_low and F_th_high detections, so Algorithm 1's r_hat_nd = unit(r_high - r_low)
     points backwards and the peg runs back to the entry, and again. An r_hat_nd with
     r_hat_nd . d < 0 is rejected (the direction is kept: the stuck detector and Bouncing
     handle the head-on wall).
  R1 steer along the contact (Exploration) -- "abort: wall-following". Algorithm 1 sets
     the direction once per contact (at F_th_high) and locks it while |F| >= F_th_low, so on
     a wall that turns towards the peg (the outer wall of an arc) x_d sinks ever deeper into
     the wall and the force climbs to f_abort. While |F| >= F_th_high the direction loses
     its part into the contact normal n = -F_n/|F_n| and leaves the wall at a peel angle:
     d <- unit(unit(d - (d.n) n) - PEEL n); the steered direction is kept, so the rule
     re-arms every step of the contact. A head-on contact (tangent part < MIN_TANGENT) is
     left to the stuck detector and Bouncing.
  R2 force leash (Exploration and Bouncing) -- every abort class: all of them are a force
     that kept rising. Above F_th_high, x_d retreats along the contact normal at up to
     v_constB (full speed from |F| = 2 F_th_high - F_th_low), so the planner never commands
     much more than F_th_high into a rigid wall, whatever direction it holds.
  R3 slide instead of a fixed (alpha, beta) (Bouncing) -- "abort: bounce into a wall". On
     entering Bouncing the motion is a unit slide s = +-perp(F_n/|F_n|) along the contact,
     plus a DETACH part away from it. The side: that of the exploration direction, the
     motion trend x_t - x_{t-m} or the long trend (R7) where one has a clear tangent part
     (forward, away from where it came from), else the side of the paper's (alpha, beta).
     While Bouncing and slipping, the slide is kept tangent to the current contact.
  R4 redirect when blocked (Bouncing) -- "abort: bounce into a wall", "abort: after
     turning back". At an L corner whose turn the force cannot tell (the end wall pushes
     straight back), the paper's side is a coin toss and its fixed direction then pushes
     into the outer wall. When the force opposes the slide (its part along -s >= BLOCK_COS
     |F| with |F| >= F_th_low: a wall ahead) the slide reverses (head-on block) or turns
     along the blocking wall (oblique block); when the peg has not moved R_th in h steps
     it reverses. At most MAX_REVERSALS redirections per bounce.
  R5 bounce exit by distance (Bouncing -> Exploration hysteresis) -- "abort: bounce into
     a wall". The paper leaves Bouncing only when |F| < F_th_low; with a fixed direction
     into a wall that never comes, and with R2/R3 it would come a few mm into the slide,
     before a blocked side is found. The robust FSM leaves Bouncing once the peg has slid
     D_FREE along s since the slide started or was redirected, or after BOUNCE_MAX s, or
     after MAX_REVERSALS redirections (then ``escape``: across the slide, forward);
     Exploration continues along s.
  R6 friction-free contact normal (all rules that use the force direction) -- found while
     building R1/R3: sliding, the sensed force leans up to atan(mu) off the wall normal
     (friction against the slip), which would steer the peg off the wall across the channel
     and make friction look like a wall ahead. F_n removes from F the part opposing the
     measured slip, at most MU_MAX times the rest.
  R7 do not turn back (all direction choices) -- "abort: after turning back". A choice that
     points more than 120 deg away from the long trend (the net motion over the whole 4 s
     position history, when >= LONG_MIN) is refused or replaced.

Transitions into Bouncing (stuck, Eq. 18) and Error (|F| > f_abort, absorbing) are the
paper's. Every function is single-instance and pure; callers ``vmap``/``jit``.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from mjx_explorer import params as params_lib
from mjx_explorer.safe_math import safe_norm, safe_normalise
from mjx_explorer.planning import fsm, modes
from mjx_explorer.planning.logic import HARD
from mjx_explorer.planning.state import PlannerState, past, record, tick

PEEL = 0.1
"""R1: sine of the angle (~6 deg) by which a steered direction leaves the wall."""
MIN_TANGENT = 0.17
"""R1/R3: a direction whose part tangent to the contact is below this (~10 deg off the
normal) counts as head-on and is not steered."""
ROTATE_MIN = 0.5
"""R4: a blocked slide whose part tangent to the blocking contact is below this (30 deg
off its normal) is reversed, else turned along the blocking wall. The sensed force at a
block mixes the wall slid along and the wall ahead, so a block counts as oblique only
well away from head-on."""
DETACH = 0.2
"""R3: part of the bounce motion along F/|F| (away from the contact), of v_constB."""
BLOCK_COS = 0.7
"""R4: the slide is blocked when the force's part against it is >= BLOCK_COS |F| (the
contact normal within 45 deg of -s) and |F| >= F_th_low. Static friction against a slide
that starts along a wall reaches mu / sqrt(1 + mu^2) |F| (0.51 at mu = 0.6): below this."""
CONTACT = 0.5
"""R3: a force of at least CONTACT F_th_low gives a contact direction (the filtered noise
is ~0.1 N); the self-tuning stiffness turning with the motion can drop a real contact
force below F_th_low."""
TREND_MIN = 0.3
"""R3: the trend picks the slide side when |unit(r_trend) . t| >= TREND_MIN."""
D_FREE = 0.03
"""R5: slide distance (m) before Bouncing may end: twice the 15 mm lateral clearance of
the peg (30 mm) in the 45 mm channel. A peg stuck at the end wall of an L corner can
already be up to ~22 mm into the turn (census), so 20 mm let wrong sides pass unblocked."""
BOUNCE_MAX = 3.0
"""R5: longest time in Bouncing, s."""
MAX_REVERSALS = 2
"""R4/R5: redirections per bounce; then Exploration resumes across the slide (escape)."""
VEL_LAG = 20
"""R6: control steps over which the slip velocity is measured (20 ms at 1 kHz)."""
LONG_MIN = 0.02
"""R7: a long trend shorter than this (m) says nothing about where the robot came from."""
BACK_COS = 0.5
"""R7: a direction more than 120 deg from the long trend turns back."""
MU_MAX = 0.8
"""R6: largest friction coefficient assumed when removing friction from the force."""
VEL_MIN = 1e-4
"""R6: slip (m over VEL_LAG steps, 5 mm/s) below which the peg counts as at rest."""

def perp(v: jax.Array) -> jax.Array:
  """v rotated by +90 deg (2,)."""
  return jnp.stack([-v[1], v[0]])


def backwards(v: jax.Array, r_long: jax.Array) -> jax.Array:
  """R7: whether unit vector ``v`` (2,) turns back on the long trend ``r_long`` (2,), m:
  ||r_long|| >= LONG_MIN and unit(r_long) . v < -BACK_COS."""
  long_hat = safe_normalise(r_long, jnp.zeros(2, jnp.float32))
  return (safe_norm(r_long) >= LONG_MIN) & (long_hat @ v < -BACK_COS)


def steer(direction: jax.Array, f: jax.Array, f_min: Any, r_long: jax.Array,
          f_norm: Any = None) -> jax.Array:
  """R1: ``direction`` (2,) without its part into the contact, leaving at PEEL.

  With n = -F/|F| (into the wall): if |F| >= f_min (``f_norm``: the magnitude to test, by
  default |F|; the raw sensed force where ``f`` is the friction-free F_n of R6), d.n > -PEEL
  (not already leaving) and
  the tangent part t = d - (d.n) n has |t| >= MIN_TANGENT, returns unit(unit(t) - PEEL n);
  otherwise ``direction`` unchanged. R7: nor when the steered direction would turn back on
  the long trend ``r_long`` (a nearly head-on contact whose tangent side is a guess, after
  a bounce left on the wrong side): the stuck detector and Bouncing decide then.
  """
  zero = jnp.zeros(2, jnp.float32)
  n_in = -safe_normalise(f, zero)
  dn = direction @ n_in
  tang = direction - dn * n_in
  new = safe_normalise(safe_normalise(tang, direction) - PEEL * n_in, direction)
  f_norm = safe_norm(f) if f_norm is None else f_norm
  ok = ((f_norm >= f_min) & (dn > -PEEL) & (safe_norm(tang) >= MIN_TANGENT)
        & ~backwards(new, r_long))
  return jnp.where(ok, new, direction)


def long_trend(state: PlannerState, x: jax.Array) -> jax.Array:
  """R7: x - (the oldest position in the history buffer), m: the net motion of the last
  L control steps (4 s with the default buffer), where the robot came from."""
  return x - past(state, x, state.history.shape[0])


def leash(x_des: jax.Array, f: jax.Array, f_n: jax.Array, params: params_lib.Params,
          dt: Any) -> jax.Array:
  """R2: x_d moved along F_n/|F_n| (the contact normal, R6) by v_constB dT clip((|F| -
  F_th_high) / (F_th_high - F_th_low), 0, 1): nothing while |F| <= F_th_high, full speed
  from |F| = 2 F_th_high - F_th_low."""
  f_norm = safe_norm(f)
  excess = jnp.clip((f_norm - params.f_high) / (params.f_high - params.f_low), 0.0, 1.0)
  away = safe_normalise(f_n, jnp.zeros(2, jnp.float32))
  return x_des + away * excess * params.v_bounce * dt


def slide_direction(r_trend: jax.Array, r_long: jax.Array, f: jax.Array, b_paper: jax.Array,
                    direction: jax.Array, f_low: Any) -> jax.Array:
  """R3: unit slide (2,) on entering Bouncing: +-t, t = perp(F/|F|), on the side of the
  exploration direction if its tangent part is >= TREND_MIN (R1 had already turned it
  along the contact), else of the trend, else of the long trend (R7: the side of the
  channel it came from over the last 4 s, when that is >= LONG_MIN long), else of the
  paper's (alpha, beta), else +t.
  Without contact (|F| < CONTACT F_th_low: the force direction is noise) the slide is
  the trend (the net motion of the last m steps), else the exploration direction.

  Args:
    r_trend: (2,) x_t - x_{t-m}, m. f: (2,) sensed force, N.
    b_paper: (2,) the paper's (alpha, beta) for the same inputs. direction: (2,) the
      exploration direction that got stuck.
  """
  zero = jnp.zeros(2, jnp.float32)
  away = safe_normalise(f, zero)
  t = perp(away)
  dr = direction @ t
  tr = safe_normalise(r_trend, zero) @ t
  lt = jnp.where(safe_norm(r_long) >= LONG_MIN, safe_normalise(r_long, zero) @ t, 0.0)
  bp = safe_normalise(b_paper, zero) @ t
  side = jnp.where(jnp.abs(bp) > 1e-3, jnp.sign(bp), 1.0)
  for score in (lt, tr, dr):  # the last assignment wins: direction, trend, long trend
    side = jnp.where(jnp.abs(score) >= TREND_MIN, jnp.sign(score), side)
  no_contact = safe_norm(f) < CONTACT * f_low
  return jnp.where(no_contact, safe_normalise(r_trend, direction), side * t)


def blocked(slide: jax.Array, f: jax.Array, params: params_lib.Params) -> jax.Array:
  """R4 (force): a wall ahead of the slide: -F.s >= BLOCK_COS |F| and |F| >= F_th_low."""
  f_norm = safe_norm(f)
  return (f_norm >= params.f_low) & (-(f @ slide) >= BLOCK_COS * f_norm)


def follow(slide: jax.Array, f: jax.Array, moving: jax.Array, params: params_lib.Params,
           r_long: Any = (0.0, 0.0)) -> jax.Array:
  """R3 (re-evaluation): the slide without its part into the current contact, where the
  peg slips (``moving``, R6: then F has no friction part against the slip), |F| >= CONTACT
  F_th_low and the slide is into the contact by less than BLOCK_COS (more is a blocked
  slide, for R4); else unchanged. A peg at rest is not followed: its static friction
  opposes the commanded slide and would turn the slide away from the wall it should slide
  along, step after step. R7: nor when the followed slide turns back on ``r_long``."""
  zero = jnp.zeros(2, jnp.float32)
  away = safe_normalise(f, zero)
  into = -(slide @ away)
  new = safe_normalise(slide + into * away, slide)
  ok = moving & (safe_norm(f) >= CONTACT * params.f_low) & (into > 0.0) & (into < BLOCK_COS)
  return jnp.where(ok & ~backwards(new, jnp.asarray(r_long, jnp.float32)), new, slide)


def slipping(state: PlannerState, x: jax.Array) -> jax.Array:
  """R6: whether the peg moves: ||x - x_{t-VEL_LAG}|| >= VEL_MIN."""
  return safe_norm(x - past(state, x, VEL_LAG)) >= VEL_MIN


def contact_force(state: PlannerState, x: jax.Array, f: jax.Array) -> jax.Array:
  """R6: the sensed force without the friction against the actual slip (2,), N.

  A peg sliding along a wall feels the normal force plus Coulomb friction against the
  slip: the force vector leans up to atan(mu) (31 deg at mu = 0.6) away from the wall
  normal, and its tangent would steer the peg off the wall at that angle, across the
  channel (zig-zag), and friction against a slide looks like a wall ahead. With the slip
  v = x - x_{t-VEL_LAG} (when slipping), F = F_par v_hat + F_perp; of an opposing F_par < 0
  at most MU_MAX |F_perp| is friction and is removed. A head-on impact (F_perp ~ 0) and a
  peg at rest keep their whole force.
  """
  v = x - past(state, x, VEL_LAG)
  v_hat = safe_normalise(v, jnp.zeros(2, jnp.float32))
  par = f @ v_hat
  perp_part = f - par * v_hat
  friction = jnp.minimum(jnp.maximum(-par, 0.0), MU_MAX * safe_norm(perp_part))
  return jnp.where(slipping(state, x), f + friction * v_hat, f)


def exploration(state: PlannerState, x: jax.Array, f: jax.Array, params: params_lib.Params,
                dt: Any) -> PlannerState:
  """Exploration: Algorithm 1 (``fsm.exploration``) with R0, then R1 (steer), R2 (leash).

  Algorithm 1 updates the detectors and may set r_hat_nd; R0 rejects an r_hat_nd that
  points backwards (r_hat_nd . d < 0: the peg recoiling from a head-on contact through the
  compliance of the controller, not a free direction; "timeout: backwards"); R1 steers the
  direction along the contact (friction removed, R6) while |F| >= F_th_high, and the
  steered direction is kept, so the next step starts from it; x_d = x_d,t-1 + d v_constE
  dT, then R2.
  """
  alg1 = fsm.exploration(state, x, f, params, dt)
  recoil = alg1.direction @ state.direction < 0.0
  direction = jnp.where(recoil, state.direction, alg1.direction)
  f_n = contact_force(state, x, f)
  direction = steer(direction, f_n, params.f_high, long_trend(state, x), safe_norm(f))
  x_des = leash(state.x_des + direction * params.v_explore * dt, f, f_n, params, dt)
  return alg1.replace(direction=direction, x_des=x_des)


def bounce_stuck(state: PlannerState, x: jax.Array, params: params_lib.Params) -> jax.Array:
  """R4 (motion): Eq. 18 on the slide (``fsm.stuck``), ||x - x_{t-h}|| < R_th with h steps
  since the slide started or last reversed."""
  return fsm.stuck(state, x, params, state.count - state.robust.rev_count)


def redirect(slide: jax.Array, f: jax.Array, f_ref: jax.Array, r_long: jax.Array,
             by_force: Any = True) -> jax.Array:
  """R4: the slide (2,) after it was blocked by the force ``f`` (2,), N (``by_force``) or
  stopped without a force against it (then as a head-on block).

  -s when the block is head-on (the part of s tangent to the blocking contact is below
  ROTATE_MIN: the wrong side of an L corner), else that tangent part, normalised (an
  oblique block: the second wall of a concave corner; slide along it). R7: if that turns
  back on the long trend ``r_long``, the candidate of {perp(F), -perp(F), -s} that is not
  backwards and most along ``f_ref`` (the unit force on entering Bouncing: away from the
  wall the bounce started on) instead.
  """
  zero = jnp.zeros(2, jnp.float32)
  away = safe_normalise(f, zero)
  tang = slide + (-(slide @ away)) * away
  oblique = by_force & (safe_norm(tang) >= ROTATE_MIN)
  new = jnp.where(oblique, safe_normalise(tang, -slide), -slide)
  t = perp(away)
  cands = jnp.stack([t, -t, -slide])
  back = jax.vmap(backwards, in_axes=(0, None))(cands, r_long)
  best = cands[jnp.argmax(cands @ f_ref - 4.0 * back)]
  return jnp.where(backwards(new, r_long), best, new)


def escape(slide: jax.Array, f: jax.Array, r_long: jax.Array) -> jax.Array:
  """R5 (give up): the direction (2,) Exploration resumes along after MAX_REVERSALS.

  Both ends of the slide were blocked (a pocket of the corner: the free way is across the
  slide). Of {s, -s, perp(s), -perp(s)}, those not into the current contact (c.F/|F| >
  -1/2) are eligible; the one most along the long trend ``r_long`` (forward), or most along
  F/|F| (away from the contact) where the long trend is shorter than LONG_MIN.
  """
  zero = jnp.zeros(2, jnp.float32)
  away = safe_normalise(f, zero)
  cands = jnp.stack([slide, -slide, perp(slide), -perp(slide)])
  into = cands @ away < -0.5
  ref = jnp.where(safe_norm(r_long) >= LONG_MIN, safe_normalise(r_long, zero), away)
  return cands[jnp.argmax(cands @ ref - 4.0 * into)]


def bouncing(state: PlannerState, x: jax.Array, f: jax.Array, params: params_lib.Params,
             dt: Any) -> PlannerState:
  """Bouncing: R4 (redirect when blocked or not moving), R3 (follow the contact), R2; the
  contact force is F_n (friction against the slip removed, R6).

  x_d,t = x_d,t-1 + (s + DETACH F/|F| [|F| >= F_th_low]) v_constB dT, then the leash.
  A redirection stores the anchor (x) and the step count, from which D_FREE and the stuck
  window of the slide are measured.
  """
  zero = jnp.zeros(2, jnp.float32)
  rb = state.robust
  f_n = contact_force(state, x, f)
  by_force = blocked(rb.slide, f_n, params)
  reverse = (by_force | bounce_stuck(state, x, params)) & (rb.reversals < MAX_REVERSALS)
  new = redirect(rb.slide, f_n, rb.f_ref, long_trend(state, x), by_force)
  slide = jnp.where(reverse, new, rb.slide)
  slide = follow(slide, f_n, slipping(state, x), params, long_trend(state, x))
  contact = (safe_norm(f_n) >= CONTACT * params.f_low).astype(jnp.float32)
  away = safe_normalise(f_n, zero)
  x_des = state.x_des + (slide + DETACH * contact * away) * params.v_bounce * dt
  return state.replace(x_des=leash(x_des, f, f_n, params, dt), robust=rb.replace(
      slide=slide, anchor=jnp.where(reverse, x, rb.anchor),
      reversals=rb.reversals + reverse.astype(jnp.int32),
      rev_count=jnp.where(reverse, state.count, rb.rev_count)))


def step(state: PlannerState, x: jax.Array, f: jax.Array, params: params_lib.Params,
         dt: Any, slot: Any = None) -> PlannerState:
  """One control-loop pass of the robust FSM (interface of ``fsm.step``, exact logic only).

  The paper's transition block (``fsm.transition``) with the robust exit and latches:
    Exploration -> Bouncing if stuck (Eq. 18, as the paper): slide = slide_direction(
      x - x_{t-m}, f, (alpha, beta), direction) (R3), anchor = x, reversals = 0;
    Bouncing -> Exploration (R5) once slid (x - anchor).s >= D_FREE, or after BOUNCE_MAX s,
      or with MAX_REVERSALS redirections made: direction = s (-s if s turns back on the
      long trend, R7; after MAX_REVERSALS: ``escape``), detector flags reset;
    any -> Error if |F| > f_abort; Error is absorbing (as the paper).
  ``Params.reading`` is not read (the robust FSM has no re-entry). Then the mode's update
  (``exploration``, ``bouncing`` or ``fsm.hold``); x is recorded first and count advances
  last, as in ``fsm.step``.
  """
  if state.soft is not None or state.robust is None:
    raise TypeError("the robust planner needs an exact planner state with robust fields: "
                    "start it with planning.select.init_for(\"robust\", ...)")
  state = record(state, x, slot)  # first: see fsm.step
  rb = state.robust
  slid = (x - rb.anchor) @ rb.slide
  too_long = state.in_mode >= jnp.round(BOUNCE_MAX / dt).astype(jnp.int32)
  gave_up = rb.reversals >= MAX_REVERSALS
  r_trend = x - past(state, x, params.m)
  f_n = contact_force(state, x, f)
  r_long = long_trend(state, x)
  slide = slide_direction(r_trend, r_long, f_n, fsm.bounce_direction(r_trend, f),
                          state.direction, params.f_low)
  resume = jnp.where(gave_up, escape(rb.slide, f_n, r_long),
                     jnp.where(backwards(rb.slide, r_long), -rb.slide, rb.slide))
  state, moves = fsm.transition(state, x, f, params, (slid >= D_FREE) | too_long | gave_up,
                                resume=resume)
  enter = moves.to_bounce
  state = state.replace(robust=rb.replace(
      slide=jnp.where(enter, slide, rb.slide), anchor=jnp.where(enter, x, rb.anchor),
      f_ref=jnp.where(enter, safe_normalise(f_n, jnp.zeros(2, jnp.float32)), rb.f_ref),
      reversals=jnp.where(enter, 0, rb.reversals),
      rev_count=jnp.where(enter, state.count, rb.rev_count)))
  updates = modes.ordered(explore=exploration, bounce=bouncing, error=fsm.hold)
  state = HARD.branches(updates, state, None, x, f, params, dt)
  return tick(state)
