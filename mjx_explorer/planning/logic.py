"""The two logics the planner is written over: exact tests (``Hard``) and sigmoid gates (``Soft``).

Algorithm 1, Algorithm 2, Eq. 18 and the FSM (``planning.fsm``) exist once, written over a
logic, as optax writes the hard and the smooth variant of one transform. A ``Cond`` is a bool
array under ``Hard`` and a float32 weight in [0, 1] under ``Soft``; the modes are an int32
under ``Hard`` and the weights w = (w_E, w_B, w_R) over Exploration, Bouncing and Error under
``Soft`` (a mean-field state: one memory, mixed modes). Under ``Soft`` every test is a gate
of temperature T,

  g(a >= b) = sigmoid((a - b) / (T s)),   g(a < b) = sigmoid((b - a) / (T s)),

with s the scale of the quantity compared (``F_SCALE`` 1 N for forces, ``R_SCALE`` 1 mm for
the stuck distance of Eq. 18, ``STEP_SCALE`` steps for the stuck window, ``RND_LOG_SCALE``
for Algorithm 1's ||r_nd|| >= 1 um guard); "and" is the product, "or" of disjoint masses
the sum, "not" 1 - c, ``where(c, a, b)`` the blend b + c (a - b), and "set a memory when c"
becomes "move it towards the new value by the share of the mass that switched" (``share``:
poses and entry values are averages over the detection / entering weights). As T -> 0
every gate is the exact comparison and the soft planner is the hard one
(tests/test_logic.py, tests/test_relaxed.py).

Exactness (the regression files compare results bit for bit): every ``Hard`` method is the
expression the former ``planner.py`` used (``jnp.where`` and ``lax.switch`` selections,
never a 0/1 blend, which is not bitwise the value selected), every ``Soft`` method the
expression of the former ``relaxed.py``, and ``Soft`` slices the mode weights afresh at
every use, as it did, so that reverse mode sums the cotangents in the same order. The logic
is a static choice (``of``: a Python ``if`` on whether the planner state carries soft
fields). The modes' order is ``planning.modes.MODES``.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
from typing import Any, Callable, ClassVar, Sequence

import jax
import jax.numpy as jnp

from mjx_explorer.safe_math import safe_normalise
from mjx_explorer.planning.modes import BOUNCE, ERROR, EXPLORE

TEMPERATURE = 0.5
"""Default temperature T, dimensionless (gate width T s)."""

F_SCALE = 1.0
"""Force scale of the threshold gates, N."""

R_SCALE = 0.001
"""Distance scale of the stuck gate (Eq. 18), m: the paper's R_th."""

STEP_SCALE = 10.0
"""Scale of the stuck-window gate in_mode >= h, control steps."""

RND_LOG_SCALE = 1.0
"""Scale of Algorithm 1's guard ||r_high - r_low|| >= 1e-6 m, in ln(||r_nd|| / 1e-6 m): at
T = 0.5 the guard opens between ~0.3 and ~3 um (a linear scale would open it halfway at 0)."""

UNIT = ("direction",)
"""Planner fields that are unit vectors: a soft mixture of them is normalised again."""


def steps(n: Any) -> jax.Array:
  """A step count stored as a float (``Params.h``, ``Params.m``) as int32."""
  return jnp.round(jnp.asarray(n)).astype(jnp.int32)


def gate(margin: Any, scale: Any, temperature: Any) -> jax.Array:
  """g(margin >= 0) = sigmoid(margin / (T scale)) in (0, 1); the step function as T -> 0."""
  return jax.nn.sigmoid(margin / (temperature * scale))


def blend(a: Any, b: Any, weight: Any) -> jax.Array:
  """a + weight (b - a): ``where(cond, b, a)`` with a soft condition."""
  return a + weight * (b - a)


def share(hit: jax.Array, total: jax.Array, tiny: float = 1e-6) -> jax.Array:
  """hit / total, 0 where total < tiny (a running average's weight of the newest sample).

  ``tiny`` keeps total^2 of the derivative far from float32 underflow (else NaN gradients);
  below it the sample's weight in anything downstream is < tiny anyway.
  """
  ok = total > tiny
  return jnp.where(ok, hit / jnp.where(ok, total, 1.0), 0.0)


@dataclasses.dataclass(frozen=True)
class Hard:
  """The paper's exact tests: ``>=``, ``<``, ``&``, ``jnp.where``, an int32 mode."""

  soft: ClassVar[bool] = False

  def ge(self, a, b, scale):
    del scale
    return a >= b

  def gt(self, a, b, scale):
    del scale
    return a > b

  def lt(self, a, b, scale):
    del scale
    return a < b

  def pos(self, a, scale):
    """a > 0."""
    del scale
    return a > 0.0

  def ge_log(self, a, b, scale):
    """a >= b for a positive a (Algorithm 1's ||r_nd|| guard)."""
    del scale
    return a >= b

  def window(self, age, h):
    """A full window of h steps (Eq. 18): age >= round(h)."""
    return age >= steps(h)

  def and_(self, *conds):
    return functools.reduce(operator.and_, conds)

  def or_(self, a, b):
    """a or b, for disjoint a and b (the masses of two transitions)."""
    return a | b

  def not_(self, c):
    return ~c

  def less(self, a, b):
    """a without its part b (b implies a)."""
    return a & ~b

  def flag(self, c):
    """A static or traced bool (a ``Params.reading`` test) as a ``Cond``."""
    return jnp.asarray(c, bool)

  def where(self, c, a, b):
    return jnp.where(c, a, b)

  def share(self, hit, total):
    """The part of ``total`` that ``hit`` is: the condition itself."""
    del total
    return hit

  def latch(self, old, new, part):
    """``new`` where ``part`` (a ``share``), else ``old``."""
    return jnp.where(part, new, old)

  def steer(self, old_unit, new_unit, c):
    """The unit direction ``new_unit`` where c, else ``old_unit``."""
    return jnp.where(c, new_unit, old_unit)

  def count(self, n, c):
    """n + 1 where c (an int32 counter)."""
    return n + c.astype(jnp.int32)

  def masses(self, state):
    """(E, B, R): the mode of ``state`` as three bools (``planning.modes``)."""
    return state.mode == EXPLORE, state.mode == BOUNCE, state.mode == ERROR

  def modes(self, e, b, r):
    """(int32 mode, (3,) one-hot bools) from the new masses (Error first, as the FSM)."""
    mode = jnp.where(r, ERROR, jnp.where(b, BOUNCE, EXPLORE)).astype(jnp.int32)
    return mode, jnp.stack([e, b, r])

  def ages(self, state, stays, weights):
    """``in_mode`` restarts unless the state stayed in its mode (``stays``: E, B, R)."""
    del weights
    stayed = functools.reduce(operator.or_, stays)
    return state.replace(in_mode=jnp.where(stayed, state.in_mode, 0))

  def bounce_age(self, state):
    """Steps since Bouncing was entered, while Bouncing."""
    return state.in_mode

  def readings(self, params):
    """(re-entry, renew every step): ``Params.reading`` == 1, == 2 (traced, per instance)."""
    return params.reading == 1, params.reading == 2

  def weigh(self, state, weights):
    del weights
    return state

  def branches(self, fns: Sequence[Callable], state, weights, *args):
    """The update of the mode ``state`` is in: every update, then a select on the mode.

    This is what ``lax.switch`` becomes under ``vmap`` (the mode is per instance), less
    one thing: the batching of ``switch`` broadcasts every operand to the batch, so a value
    the batch shares (``stages.Lockstep``'s planner count) would index the history per
    instance inside the updates again (a gather; the robust planner reads its history
    there). Selected here, it stays one index for the batch; the values are the same."""
    del weights
    mode = jnp.clip(state.mode, 0, len(fns) - 1)
    outs = [fn(state, *args) for fn in fns]
    return jax.tree_util.tree_map(lambda *xs: jax.lax.select_n(mode, *xs), *outs)


@dataclasses.dataclass(frozen=True)
class Soft:
  """Sigmoid gates of temperature ``temperature`` (a float or a traced scalar), mode weights;
  ``reading``: the static ``Params.reading`` (0, 1 or 2) of the planner."""

  temperature: Any = TEMPERATURE
  reading: int = 0
  soft: ClassVar[bool] = True

  def ge(self, a, b, scale):
    return gate(a - b, scale, self.temperature)

  gt = ge

  def lt(self, a, b, scale):
    return gate(b - a, scale, self.temperature)

  def pos(self, a, scale):
    return gate(a, scale, self.temperature)

  def ge_log(self, a, b, scale):
    """The gate on ln(a / b), a clamped at 1e-12 (a linear gate would open halfway at 0)."""
    return gate(jnp.log(jnp.maximum(a, 1e-12) / b), scale, self.temperature)

  def window(self, age, h):
    """g(age >= h - 1/2) on the scale ``STEP_SCALE``; ``age`` is a mean age (float)."""
    return gate(age - h + 0.5, STEP_SCALE, self.temperature)

  def and_(self, *conds):
    return functools.reduce(operator.mul, conds)

  def or_(self, a, b):
    return a + b

  def not_(self, c):
    return 1.0 - c

  def less(self, a, b):
    return a - b

  def flag(self, c):
    return jnp.asarray(c, bool).astype(jnp.float32)

  def where(self, c, a, b):
    return blend(b, a, c)

  def share(self, hit, total):
    return share(hit, total)

  def latch(self, old, new, part):
    return blend(old, new, part)

  def steer(self, old_unit, new_unit, c):
    return safe_normalise(blend(old_unit, new_unit, c), old_unit)

  def count(self, n, c):
    """The expected count: n + c."""
    return n + c

  def masses(self, state):
    w = state.soft.weights
    return w[EXPLORE], w[BOUNCE], w[ERROR]

  def modes(self, e, b, r):
    """(argmax mode, (3,) weights) from the new masses, renormalised: float32 rounding
    (1 - 1e-8 = 1) would let the total mass drift."""
    w = jnp.stack([e, b, r])
    w = w / jnp.sum(w)
    return jnp.argmax(w).astype(jnp.int32), w

  def ages(self, state, stays, weights):
    """Mean ages of the Exploration and Bouncing masses: the mass that stays ages, the mass
    entering is new (``weights`` sliced at each use: see the module docstring)."""
    state = state.replace(in_mode=state.in_mode * share(stays[EXPLORE], weights[EXPLORE]))
    if state.soft.in_bounce is None:  # tracked for reading 1 only
      return state
    in_bounce = state.soft.in_bounce * share(stays[BOUNCE], weights[BOUNCE])
    return state.replace(soft=state.soft.replace(in_bounce=in_bounce))

  def bounce_age(self, state):
    return state.soft.in_bounce

  def readings(self, params):
    """The static reading of the soft state (``Params.reading`` is not read): reading 0 then
    traces no term of readings 1 and 2, which keeps its program, and so its floats (XLA
    contracts a * b + c into one rounding), the former relaxed planner's, bit for bit."""
    del params
    return self.reading == 1, self.reading == 2

  def weigh(self, state, weights):
    """Stores the new mode weights."""
    return state.replace(soft=state.soft.replace(weights=weights))

  def branches(self, fns: Sequence[Callable], state, weights, *args):
    """The weighted sum of every mode's update: field <- field + sum_j w_j (update_j - field).

    A branch that leaves a field as it is (the same array) adds nothing to it; unit fields
    (``UNIT``) are normalised again. The ring buffer is never mixed (no branch writes it).
    """
    outs = [fn(state, *args) for fn in fns]
    changes = {}
    for field in dataclasses.fields(state):
      old = getattr(state, field.name)
      moved = [(j, getattr(out, field.name)) for j, out in enumerate(outs)
               if getattr(out, field.name) is not old]
      if not moved:
        continue
      if not isinstance(old, jax.Array):
        raise TypeError(f"the soft logic cannot mix the planner field {field.name!r}")
      mixed = old
      for j, new in moved:
        mixed = mixed + weights[j] * (new - old)
      changes[field.name] = safe_normalise(mixed, old) if field.name in UNIT else mixed
    return state.replace(**changes)


HARD = Hard()
"""The exact logic (the paper's planner)."""


def of(state: Any) -> Hard | Soft:
  """The logic of a planner state: ``Soft`` at its temperature where it carries soft fields."""
  return HARD if state.soft is None else Soft(state.soft.temperature, state.soft.reading)
