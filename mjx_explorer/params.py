"""Planner and controller parameters (``Params``), the paper's profiles, validation.

``Params`` holds float arrays only: it is what a sweep vmaps over and what optax
updates. Integer-valued quantities (the history lengths ``h`` and ``m``, in
control steps) are stored as floats and rounded where they index a buffer, so a
whole population of parameter sets is one pytree with a leading batch axis.

Defaults are the paper's values (Kato et al. 2022, Sec. III-IV; docs/FACTS.md).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Sequence

import jax.numpy as jnp
import numpy as np

from mjx_explorer import pytree


class ParamsError(ValueError):
  """A parameter value that the method cannot run with."""


@pytree.dataclass
class Params:
  """Gains, thresholds, speeds and sensing of one explorer (all float scalars).

  Attributes:
    k_max: stiffness along the motion vector, N/m (Eq. 11, Sigma_k[0]).
    k_min: stiffness across the motion vector, N/m (Eq. 11, Sigma_k[1:]).
    zeta: damping ratio, d = 2 zeta sqrt(k) (Eq. 12).
    k_rot: rotational stiffness holding the peg vertical, N m/rad.
    zeta_rot: rotational damping ratio (d_rot = 2 zeta_rot sqrt(k_rot)).
    k_null: null-space posture stiffness, N m/rad (tau_st of Eq. 2).
    f_low: F_th_low of Algorithm 1, N.
    f_high: F_th_high of Algorithm 1, N.
    f_abort: force above which the FSM enters Error and aborts, N.
    r_th: stuck radius R_th of Eq. 18, m.
    h: stuck window h of Eq. 18, control steps (1 kHz: 500 = 500 ms).
    m: trend window m of Algorithm 2, control steps.
    v_explore: v_constE of Algorithm 1, m/s.
    v_bounce: v_constB of Algorithm 2, m/s.
    noise_std: white noise on each sensed joint torque, N m (N for the floating peg); the
      default 0.05 is an assumption of the order of the Franka torque sensors (REPRODUCTION.md).
    filter_hz: cut-off of the first-order low-pass on the force estimate, Hz.
    pinv_damping: damping lambda of pinv(J^T) = (J J^T + lambda^2 I)^-1 J, -.
    bias_x, bias_y: constant bias added to the force estimate (world frame), N: the Franka's
      model-based estimate is off by a few N (docs/CALIBRATION.md); 0 = none. No z part: the
      planner reads the planar estimate only, so a z bias would be a dead field.
    latency: delay of the force estimate the planner sees, control steps (0 = the
      one-period delay the loop always has; at most ``MAX_LATENCY``; rounded).
    joint_friction: scale of the joint friction the torque command fights (0 = none, 1 = the
      Gaz et al. 2019 model on the Panda; the peg's equivalent in ``world/robot.py``).
    payload_error: the gravity-compensation error, kg: the payload's true mass minus the one
      the controller compensates (0 = exact). Its weight ``payload_error * G`` acts down on
      the tcp, unmodelled by the torque law (as qfrc_applied, through J^T), and the
      model-based estimate sees it as an external force along -z (the z part of the bias;
      the planar estimate the planner reads is unchanged, ``f_avg_3d`` counts it).
      docs/FIDELITY.md, the floor-contact hypothesis H1.
    variant: planner variant where the rollout is built with ``planner="switch"``:
      0 = the paper's literal planner, 1 = the robust variant (a traced switch, so both
      run in one compiled sweep). Not a tunable quantity.
    reading: how the paper's planner reads two points Sec. III-C leaves open
      (``planning.fsm``'s module docstring; the robust variant has none: ``run`` and
      ``sweep`` refuse a reading with planner "robust" (``planning.select.TABLE``), and
      "switch" instances of variant 1 ignore it). 0 = the reference reading:
      Bouncing's (alpha, beta) are computed once on entering it and Eq. 18 is tested in
      Exploration only; 1 = "re-entry": Eq. 18 is also tested while Bouncing, and a robot
      stuck there enters Bouncing again (Algorithm 2's Initialization runs again); 2 =
      "every step": Algorithm 2's Initialization is re-evaluated every control step of
      Bouncing (r_trend and F_ext of that step). A traced choice, so one compiled sweep
      compares the readings. Not a tunable quantity; the soft logic takes it statically
      (``planning.select.init_for``'s ``reading``), and tune's "grad" estimator runs 0 only.
    tank: 1 = the energy tank limits the self-tuning unit's stiffness changes to what it can
      pay (``control.energy``; beyond the paper), 0 = the paper's unit (the tank is only
      observed). A traced switch. Not a tunable quantity.
    tank_init: the tank's energy at t = 0, J. tank_min: the level it never goes below, J.
    tank_max: the cap of its refill, J (tank_min <= tank_init <= tank_max).
    tank_share: the share of the damping dissipation that refills the tank, in [0, 1].
  """

  k_max: Any = 1000.0
  k_min: Any = 300.0
  zeta: Any = 1.0
  k_rot: Any = 30.0
  zeta_rot: Any = 1.0
  k_null: Any = 5.0
  f_low: Any = 5.0
  f_high: Any = 7.0
  f_abort: Any = 60.0
  r_th: Any = 0.001
  h: Any = 500.0
  m: Any = 2000.0
  v_explore: Any = 0.04
  v_bounce: Any = 0.05
  noise_std: Any = 0.05
  filter_hz: Any = 50.0
  pinv_damping: Any = 0.01
  bias_x: Any = 0.0
  bias_y: Any = 0.0
  latency: Any = 0.0
  joint_friction: Any = 0.0
  payload_error: Any = 0.0
  variant: Any = 0.0
  reading: Any = 0.0
  tank: Any = 0.0
  tank_init: Any = 0.05
  tank_min: Any = 0.01
  tank_max: Any = 0.1
  tank_share: Any = 0.5


FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Params))

PROFILES: dict[str, dict[str, float]] = {
    "high": {"k_max": 1000.0, "k_min": 1000.0},
    "low": {"k_max": 300.0, "k_min": 300.0},
    "self-tuning": {"k_max": 1000.0, "k_min": 300.0},
}
"""The paper's three impedance profiles (Sec. IV-B): constant high, constant low, self-tuning."""


def make(profile: str | None = None, **overrides: float) -> Params:
  """Returns validated ``Params`` with float32 leaves: paper defaults, a profile, overrides.

  Raises:
    ParamsError: unknown profile or field, or values the method cannot run with.
  """
  values: dict[str, float] = {}
  if profile is not None:
    if profile not in PROFILES:
      raise ParamsError(
          f"profile: unknown profile {profile!r} (choose from {', '.join(PROFILES)})")
    values.update(PROFILES[profile])
  for name, value in overrides.items():
    if name not in FIELDS:
      raise ParamsError(f"{name}: unknown parameter (known: {', '.join(FIELDS)})")
    values[name] = value
  params = Params(**{k: float(v) for k, v in values.items()})
  check_params(params)
  return as_arrays(params)


def from_mapping(mapping: Mapping[str, Any], where: str = "params") -> Params:
  """``make`` from a mapping (a TOML table); an optional key ``profile`` picks the base."""
  mapping = dict(mapping)
  profile = mapping.pop("profile", None)
  try:
    return make(profile, **mapping)
  except (TypeError, ValueError) as err:
    raise ParamsError(f"{where}.{err}") from None


def as_arrays(params: Params) -> Params:
  """Every leaf as a float32 jax array (scalars stay scalars, batches stay batches)."""
  return Params(**{k: jnp.asarray(getattr(params, k), jnp.float32) for k in FIELDS})


def to_dict(params: Params) -> dict[str, float]:
  """Plain floats of an unbatched ``Params``, for JSON and TOML."""
  return {k: float(np.asarray(getattr(params, k))) for k in FIELDS}


@dataclasses.dataclass(frozen=True)
class Rule:
  """What values one ``Params`` field may take: the one rule table of validation and tuning.

  Attributes:
    lo: lower limit (None: none); ``lo_open``: ``> lo`` rather than ``>= lo``.
    hi: upper limit, inclusive (None: none).
    steps: a history length in control steps, in [1, MAX_HISTORY] (checked after the rest).
    choices: the discrete values of a choice field, with their ``labels``; never tuned.
    unit: for messages and docs.
  """

  lo: float | None = None
  lo_open: bool = False
  hi: float | None = None
  steps: bool = False
  choices: tuple[float, ...] = ()
  labels: str = ""
  unit: str = ""

  @property
  def tunable(self) -> bool:
    return not self.choices


MAX_LATENCY = 32
"""Longest force-estimate delay, control steps (the delay buffer holds MAX_LATENCY + 1)."""

MAX_PAYLOAD_ERROR = 1.0
"""Largest gravity-compensation error, kg: the Franka's rated payload is 3 kg and its
payload identification is good to a few hundred grams; 1 kg (10 N) bounds any plausible
error with margin (docs/FIDELITY.md fixes the fitted range inside it)."""

G = 9.81
"""Gravity, m/s^2 (the scenes' MuJoCo default), for the payload's weight."""

_POS, _NONNEG = Rule(0.0, True), Rule(0.0)
RULES: dict[str, Rule] = {
    "k_max": Rule(0.0, True, unit="N/m"), "k_min": Rule(0.0, True, unit="N/m"), "zeta": _POS,
    "k_rot": Rule(0.0, True, unit="N m/rad"), "zeta_rot": _POS,
    "k_null": Rule(0.0, unit="N m/rad"), "f_low": Rule(0.0, True, unit="N"),
    "f_high": Rule(0.0, True, unit="N"), "f_abort": Rule(0.0, True, unit="N"),
    "r_th": Rule(0.0, True, unit="m"), "h": Rule(0.0, True, steps=True, unit="control steps"),
    "m": Rule(0.0, True, steps=True, unit="control steps"),
    "v_explore": Rule(0.0, True, unit="m/s"), "v_bounce": Rule(0.0, True, unit="m/s"),
    "noise_std": _NONNEG, "filter_hz": Rule(0.0, True, unit="Hz"), "pinv_damping": _NONNEG,
    "bias_x": Rule(unit="N"), "bias_y": Rule(unit="N"),
    "latency": Rule(0.0, hi=MAX_LATENCY, unit="control steps"), "joint_friction": _NONNEG,
    "payload_error": Rule(-MAX_PAYLOAD_ERROR, hi=MAX_PAYLOAD_ERROR, unit="kg"),
    "variant": Rule(choices=(0.0, 1.0), labels="0 (paper) or 1 (robust)"),
    "reading": Rule(choices=(0.0, 1.0, 2.0), labels="0 (once), 1 (re-entry) or 2 (every step)"),
    "tank": Rule(choices=(0.0, 1.0), labels="0 (off: the paper) or 1 (on)"),
    "tank_init": Rule(0.0, unit="J"), "tank_min": Rule(0.0, unit="J"),
    "tank_max": Rule(0.0, unit="J"), "tank_share": Rule(0.0, hi=1.0),
}
"""The rule of every field, in ``FIELDS`` order."""

F_GAP = 0.01
"""Smallest gap the tuner's projection keeps in the strict orderings f_low < f_high < f_abort, N."""

ORDER: tuple[tuple[str, str, float], ...] = (
    ("k_min", "k_max", 0.0), ("f_low", "f_high", F_GAP), ("f_high", "f_abort", F_GAP),
    ("tank_min", "tank_init", 0.0), ("tank_init", "tank_max", 0.0))
"""Orderings (lower, upper, gap): lower <= upper (gap 0) or lower < upper (the projection keeps
``gap``)."""

MAX_HISTORY = 4000
"""Length of the position ring buffer, control steps: bounds h and m (4 s at 1 kHz)."""


def check_params(params: Params) -> None:
  """Checks ``RULES`` and ``ORDER`` on concrete (possibly batched) values.

  Order: all finite, then the open lower limits (> 0), the choices, the closed lower limits
  (>= 0), the upper limits, the orderings and the step ranges, each in ``FIELDS`` order.

  Raises:
    ParamsError: naming the first offending field, e.g. ``k_min: 1200 > k_max 1000``.
  """
  v = {k: np.asarray(getattr(params, k), np.float64) for k in FIELDS}
  for name, arr in v.items():
    if not np.all(np.isfinite(arr)):
      raise ParamsError(f"{name}: must be finite, got {arr}")
  for name, r in RULES.items():
    if r.lo is not None and r.lo_open and np.any(bad := v[name] <= r.lo):
      raise ParamsError(f"{name}: must be > {r.lo:g}, got {_first(v[name], bad)}")
  for name, r in RULES.items():
    if r.choices and np.any(bad := ~np.isin(v[name], r.choices)):
      raise ParamsError(f"{name}: must be {r.labels}, got {_first(v[name], bad)}")
  for name, r in RULES.items():
    if r.lo is not None and not r.lo_open and np.any(bad := v[name] < r.lo):
      raise ParamsError(f"{name}: must be >= {r.lo:g}, got {_first(v[name], bad)}")
  for name, r in RULES.items():
    if r.hi is not None and np.any(bad := v[name] > r.hi):
      raise ParamsError(f"{name}: must be <= {r.hi:g}, got {_first(v[name], bad)}")
  for lo, hi, gap in ORDER:
    _ordered(v, lo, hi, strict=gap > 0)
  for name, r in RULES.items():
    if r.steps and np.any(bad := (v[name] < 1) | (v[name] > MAX_HISTORY)):
      raise ParamsError(
          f"{name}: must be in [1, {MAX_HISTORY}] control steps, got {_first(v[name], bad)}")


def check_bounds(name: str, lo: float, hi: float) -> str | None:
  """The problem with tuning ``name`` within [lo, hi] (``RULES``), or None."""
  if name not in RULES or not RULES[name].tunable:
    known = ", ".join(k for k, r in RULES.items() if r.tunable)
    return f"not a tunable parameter (known: {known})"
  r = RULES[name]
  if not lo < hi:
    return f"empty bounds: lo {lo:g} >= hi {hi:g}"
  if r.steps:
    if lo < 1 or hi > MAX_HISTORY:
      return f"bounds must lie in [1, {MAX_HISTORY}] control steps"
  elif r.lo is not None and (lo <= r.lo if r.lo_open else lo < r.lo):
    return f"lower bound must be {'>' if r.lo_open else '>='} {r.lo:g}, got {lo:g}"
  if r.hi is not None and hi > r.hi:
    return f"upper bound must be <= {r.hi:g}, got {hi:g}"
  return None


def stack(values: Sequence[Params | Mapping[str, Any]], dtype: Any = np.float32) -> Params:
  """One batched ``Params`` (numpy leaves of ``dtype``, leading axis) from parameter sets."""
  rows = [v if isinstance(v, Mapping) else {k: getattr(v, k) for k in FIELDS} for v in values]
  return Params(**{k: np.array([np.asarray(r[k]) for r in rows], dtype) for k in FIELDS})


def _first(arr: np.ndarray, bad: np.ndarray) -> float:
  return float(np.broadcast_to(arr, bad.shape)[bad].flat[0])


def _ordered(v: dict[str, np.ndarray], lo: str, hi: str, strict: bool) -> None:
  bad = v[lo] >= v[hi] if strict else v[lo] > v[hi]
  if np.any(bad):
    a = _first(v[lo], np.broadcast_to(bad, np.broadcast(v[lo], v[hi]).shape))
    b = _first(v[hi], np.broadcast_to(bad, np.broadcast(v[lo], v[hi]).shape))
    rel = ">=" if strict else ">"
    raise ParamsError(f"{lo}: {a:g} {rel} {hi} {b:g} (need {lo} {'<' if strict else '<='} {hi})")
