"""The tuner's space: normalised coordinates, projection onto the feasible set, the objective.

The tuned parameters live in u_i = (p_i - lo_i) / (hi_i - lo_i) (the config's bounds); after
each optimiser step u is projected: each parameter into its bounds, then the orderings of
``params.ORDER`` (k_min <= k_max, f_low < f_high < f_abort with the gap ``params.F_GAP``).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import jax
import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.study.configs import Objective, TuneConfig

V_REF = 0.04
"""Reference speed of the CT normalisation, m/s: the paper's v_constE."""


def to_unit(config: TuneConfig, values: Mapping[str, float]) -> np.ndarray:
  """u = (p - lo) / (hi - lo) of the tuned parameters, (d,)."""
  lo, hi = np.array(config.lo), np.array(config.hi)
  return (np.array([values[k] for k in config.names]) - lo) / (hi - lo)


def from_unit(config: TuneConfig, u: np.ndarray) -> dict[str, float]:
  """Every ``Params`` field: the base values with the tuned ones at lo + u (hi - lo)."""
  values = dict(config.base)
  for k, a, b, x in zip(config.names, config.lo, config.hi, np.asarray(u, np.float64)):
    values[k] = float(a + x * (b - a))
  return values


def params_at(base: params_lib.Params, names: Sequence[str], lo: jax.Array, hi: jax.Array,
              u: jax.Array) -> params_lib.Params:
  """``Params`` with the tuned fields at lo + u (hi - lo) (traceable: differentiate in u)."""
  p = lo + u * (hi - lo)
  return base.replace(**{k: p[i] for i, k in enumerate(names)})


def project_values(config: TuneConfig, values: Mapping[str, float]) -> dict[str, float]:
  """Feasible values near ``values``: each in its bounds, then k_min <= k_max and
  f_low < f_high < f_abort (gap ``params.F_GAP``), a violated pair meeting at its midpoint."""
  bounds = {k: (v, v) for k, v in config.base}
  bounds.update({k: (a, b) for k, a, b in zip(config.names, config.lo, config.hi)})
  v = {k: float(np.clip(values[k], *bounds[k])) for k in bounds}
  clip = lambda k, x: float(np.clip(x, *bounds[k]))
  for _ in range(len(params_lib.ORDER) + 1):
    for a, c, gap in params_lib.ORDER:
      if v[a] + gap > v[c]:
        mid = 0.5 * (v[a] + v[c])
        v[a], v[c] = clip(a, mid - 0.5 * gap), clip(c, mid + 0.5 * gap)
        v[a] = max(min(v[a], v[c] - gap), bounds[a][0])
        v[c] = min(max(v[c], v[a] + gap), bounds[c][1])
  return v


def project(config: TuneConfig, u: np.ndarray) -> np.ndarray:
  """``project_values`` in the normalised space."""
  return to_unit(config, project_values(config, from_unit(config, u)))


def feasible(config: TuneConfig, values: Mapping[str, float], tol: float = 1e-6) -> bool:
  """Whether ``values`` lie in the bounds and meet ``params.ORDER`` (and ``params.check_params``)."""
  for k, a, b in zip(config.names, config.lo, config.hi):
    if not a - tol * max(1.0, abs(a)) <= values[k] <= b + tol * max(1.0, abs(b)):
      return False
  if any(values[a] + gap > values[c] + tol for a, c, gap in params_lib.ORDER):
    return False
  try:
    params_lib.check_params(params_lib.Params(**values))
  except params_lib.ParamsError:
    return False
  return True


# ---------------------------------------------------------------------------- objective


def objective_value(obj: Objective, met: Mapping[str, Any], length: Any) -> Any:
  """J of one instance (or elementwise of a batch): numpy or jax, soft or hard metrics."""
  return (met["f_avg"] + obj.w_ct * met["ct"] * V_REF / length + obj.w_ed * met["ed"] / length
          + obj.penalty * (1.0 - met["success"]))


def finite_mean(values: np.ndarray, grads: np.ndarray | None = None
                ) -> tuple[float, np.ndarray | None, int]:
  """Mean over the instances whose value (and gradient row) is finite; never averages NaN.

  Args:
    values: (n,) per-instance objectives. grads: optional (n, d) per-instance gradients.
  Returns:
    (mean value, mean gradient (d,) or None, number of instances left out). With no finite
    instance the mean is NaN and the gradient zero (the caller skips the update).
  """
  values = np.asarray(values, np.float64)
  ok = np.isfinite(values)
  if grads is not None:
    grads = np.asarray(grads, np.float64)
    ok &= np.all(np.isfinite(grads), axis=-1)
  n_bad = int(np.sum(~ok))
  if not ok.any():
    return float("nan"), None if grads is None else np.zeros(grads.shape[-1]), n_bad
  mean = float(np.mean(values[ok]))
  return mean, None if grads is None else np.mean(grads[ok], axis=0), n_bad
