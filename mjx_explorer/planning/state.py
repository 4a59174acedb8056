"""The planner's per-instance memory, one layout for every planner and both logics.

Positions and forces are D-vectors, m and N: D = 2, planar (x, y), for a planar maze, and
D = 3, (x, y, z), for a 3-D maze (``world.maze3d``; docs/MAZES_3D.md). D is static: it is the
size of ``init``'s ``x0``, and every array of the state has it, so a planar maze traces the
planar program of before (the 3-D planner's z-free special case). The history is a ring buffer of actual positions with one
slot more than the longest lag, so that ``record`` (at the start of a step) writes a slot
none of the step's reads uses and XLA updates the buffer in place. Leaf dtypes follow the
logic (``planning.logic``): bool / int32 under the exact logic, float32 weights, counts and
ages under the soft one, which also carries ``SoftFields``; the robust planner's own memory
is ``RobustFields``. The tree structure is fixed at ``init``.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from mjx_explorer import params as params_lib
from mjx_explorer import pytree
from mjx_explorer.safe_math import safe_normalise
from mjx_explorer.planning.logic import steps
from mjx_explorer.planning.modes import BOUNCE, ERROR, EXPLORE, N_MODES  # noqa: F401
from mjx_explorer.planning.modes import NAMES as MODE_NAMES  # noqa: F401  (planning.modes)


@pytree.dataclass
class SoftFields:
  """The soft logic's own memory.

  Attributes:
    weights: (N_MODES,) mode weights w_E, w_B, w_R (``planning.modes``); sum 1.
    in_bounce: float, mean age of the Bouncing mass, steps (the window of ``reading`` 1;
      None under the other readings, which do not trace it).
    temperature: float, T of every gate (not differentiated).
    reading: static int, the ``Params.reading`` the soft planner implements (one compiled
      program per reading: ``logic.Soft.readings``).
  """

  weights: jax.Array
  in_bounce: jax.Array | None
  temperature: jax.Array
  reading: int = pytree.static_field(default=0)


@pytree.dataclass
class RobustFields:
  """The robust planner's own memory (``planning.robust``).

  Attributes:
    slide: (2,) unit slide direction of Bouncing.
    anchor: (2,) position where the slide started or last reversed, m.
    reversals: int32, slide reversals in the current bounce.
    rev_count: int32, ``count`` at the last slide reversal or bounce entry.
    f_ref: (2,) unit contact force on entering Bouncing.
  """

  slide: jax.Array
  anchor: jax.Array
  reversals: jax.Array
  rev_count: jax.Array
  f_ref: jax.Array


@pytree.dataclass
class PlannerState:
  """Per-instance planner memory.

  Attributes:
    mode: int32 scalar, EXPLORE, BOUNCE or ERROR (soft: the most probable mode, for the
      metrics, the freeze of a finished instance and traces; not differentiated).
    x_des: (D,) desired position x_d (xy, or xyz in a 3-D maze), m.
    direction: (D,) unit exploration direction r_hat_nd (Alg. 1 line 11).
    low_detected, high_detected: F_th_low / F_th_high detected (Alg. 1); soft: weights.
    r_low, r_high: (D,) poses stored at F_th_low / F_th_high, m (soft: averaged over the
      detection weights).
    bounce_trend: (D,) r_trend = x_t - x_{t-m} on entering Bouncing, m (soft: averaged
      over the entering mass). bounce_force: (D,) the force on entering Bouncing, N.
    bounce_dir: (D,) (alpha, beta[, gamma]) of Alg. 2, each in [-1, 1], set on entering Bouncing
      (exact logic; the soft one computes them from the entry trend and force where they
      are used, the sign of an averaged force: ``planning.fsm.alpha_beta``).
    history: (L + 1, D) ring buffer of actual positions x, m; slot count % (L + 1) next.
    count: int32, number of positions pushed so far.
    in_mode: control steps since the current mode was entered (soft: mean age of the
      Exploration mass, float).
    n_bounces: number of entries into Bouncing (soft: expected number, float).
    soft: ``SoftFields`` under the soft logic, else None.
    robust: ``RobustFields`` for the planners "robust" and "switch", else None.
  """

  mode: jax.Array
  x_des: jax.Array
  direction: jax.Array
  low_detected: jax.Array
  high_detected: jax.Array
  r_low: jax.Array
  r_high: jax.Array
  bounce_trend: jax.Array
  bounce_force: jax.Array
  bounce_dir: jax.Array
  history: jax.Array
  count: jax.Array
  in_mode: jax.Array
  n_bounces: jax.Array
  soft: SoftFields | None = None
  robust: RobustFields | None = None


def init(x0: jax.Array, heading_xy: jax.Array, history_len: int = params_lib.MAX_HISTORY,
         temperature: Any = None, robust: bool = False, reading: int = 0) -> PlannerState:
  """Planner state at the start: Exploration from ``x0`` (D,), m, along ``heading_xy`` (D,).

  D = 2 (planar) or 3 (a 3-D maze) is ``x0``'s size; the heading must have it too. The
  heading is normalised (fallback +x); the history (history_len + 1, D) is filled with
  x0: lags up to ``history_len`` stay readable while the step's own x sits in the extra slot.
  ``temperature``: None for the exact logic, else T of the soft one (mode weights one-hot on
  Exploration, flags, counts and ages as float32) and ``reading`` its static reading (the
  exact logic reads the traced ``Params.reading``). ``robust``: carry ``RobustFields``.
  """
  if int(reading) != reading or int(reading) not in (0, 1, 2):
    raise ValueError(f"reading: must be 0, 1 or 2, got {reading!r}")
  x0 = jnp.asarray(x0, jnp.float32)
  dim = x0.shape[-1]
  if dim not in (2, 3) or jnp.shape(heading_xy)[-1] != dim:
    raise ValueError(f"planner: x0 and heading must both be 2-vectors (planar) or 3-vectors "
                     f"(3-D maze), got {x0.shape} and {jnp.shape(heading_xy)}")
  if robust and dim != 2:
    raise ValueError("planner: the robust rules (planning.robust) are planar: a 3-D maze "
                     "runs the paper's planner")
  heading = safe_normalise(jnp.asarray(heading_xy, jnp.float32), jnp.eye(dim)[0])
  zero2 = jnp.zeros(dim, jnp.float32)
  exact = temperature is None
  flag = jnp.bool_(False) if exact else jnp.float32(0.0)
  count = jnp.int32(0) if exact else jnp.float32(0.0)
  soft = None if exact else SoftFields(
      weights=jax.nn.one_hot(EXPLORE, N_MODES, dtype=jnp.float32),
      in_bounce=jnp.float32(0.0) if int(reading) == 1 else None,
      temperature=jnp.asarray(temperature, jnp.float32), reading=int(reading))
  extra = None if not robust else RobustFields(
      slide=heading, anchor=x0, reversals=jnp.int32(0), rev_count=jnp.int32(0), f_ref=zero2)
  return PlannerState(
      mode=jnp.int32(EXPLORE), x_des=x0, direction=heading, low_detected=flag,
      high_detected=flag, r_low=x0, r_high=x0, bounce_trend=zero2, bounce_force=zero2,
      bounce_dir=zero2, history=jnp.broadcast_to(x0, (history_len + 1, dim)),
      count=jnp.int32(0), in_mode=count, n_bounces=count, soft=soft, robust=extra)


def past(state: PlannerState, x: jax.Array, lag: Any) -> jax.Array:
  """Position x_{t-lag} (D,), m: ``x`` itself for lag 0, else from the ring buffer.

  ``lag`` (traced int or float, rounded) is clamped to [0, L] (L + 1 slots); before ``lag``
  samples were pushed the oldest available one is returned (x0 of ``init`` while nothing was
  pushed). The same whether or not x_t was already ``record``-ed: its slot is count % (L + 1),
  which no lag in [1, L] reads; the one exception is count 0, where that slot is also the
  oldest and a recorded x_0 is returned instead of ``init``'s x0 (the same point at rest).
  """
  length = state.history.shape[0]
  lag = jnp.clip(steps(lag), 0, length - 1)
  idx = jnp.where(lag > state.count, 0, (state.count - lag) % length)
  return jnp.where(lag == 0, x, state.history[idx])


def record(state: PlannerState, x: jax.Array, slot: Any = None) -> PlannerState:
  """Writes ``x`` (D,) into the ring buffer slot count % (L + 1); count is unchanged.

  ``slot``: that slot computed by the caller outside ``vmap`` where every instance of the
  batch has the same count (``rollout.advance``: all start at 0 and step together). Under
  ``vmap`` a per-instance slot makes the write a batched scatter (on CPU a loop over the
  instances); an unbatched one is a ``dynamic_update_slice``. ``None``: the own count.
  """
  if slot is None:
    history = state.history.at[state.count % state.history.shape[0]].set(x)
  else:
    history = jax.lax.dynamic_update_slice(
        state.history, jnp.asarray(x, state.history.dtype)[None], (slot, jnp.int32(0)))
  return state.replace(history=history)


def tick(state: PlannerState) -> PlannerState:
  """The end of a control step: count and the steps in the current mode advance by one."""
  soft = state.soft
  if soft is not None and soft.in_bounce is not None:
    soft = soft.replace(in_bounce=soft.in_bounce + 1)
  return state.replace(count=state.count + 1, in_mode=state.in_mode + 1, soft=soft)


def push(state: PlannerState, x: jax.Array, slot: Any = None) -> PlannerState:
  """``record`` then ``tick``: appends ``x`` (D,) to the history (to build one in tests)."""
  return tick(record(state, x, slot))
