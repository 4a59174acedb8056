"""The run table a newcomer reads without the docs: outcomes in words, units on every column,
a legend (the files beside it are strict JSON: ``summary.jsonable``).

Outcomes (``metrics.OUTCOMES``): "success" (the peg crossed the exit line), "error" (the FSM
aborted: the sensed force exceeded ``Params.f_abort``, the paper's safety stop), "timeout"
(neither within the time limit). The table writes the abort with its threshold,
"abort (60 N)", so that nobody has to know that "error" means the 60 N stop.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from mjx_explorer.study import stats

COLUMNS = (
    # key, header, format, legend
    ("outcome", "outcome", "{}", "success: crossed the exit line; abort (F N): the sensed force "
     "exceeded f_abort, the safety stop; timeout: neither within the time limit"),
    ("ct", "CT (s)", "{:.1f}", "completion time of a success"),
    ("ed", "ED (m)", "{:.3f}", "distance travelled by the peg"),
    ("f_avg", "F_avg (N)", "{:.1f}", "mean sensed contact force (the force estimate)"),
    ("f_avg_true", "F_avg true (N)", "{:.1f}", "mean true contact force (the simulator's)"),
    ("f_peak", "F_peak (N)", "{:.1f}", "largest sensed force"),
    ("dx_max", "dx_max (m)", "{:.3f}", "largest tracking error |x_d - x|"),
    ("n_bounces", "bounces (-)", "{}", "entries into Bouncing (Algorithm 2)"),
    ("t_bounce", "t_bounce (s)", "{:.1f}", "time spent Bouncing"),
)


def outcome_label(outcome: str, f_abort: float | None) -> str:
  """``"error"`` -> ``"abort (60 N)"`` (the FSM's stop at ``f_abort``); others unchanged."""
  if outcome != "error":
    return outcome
  return "abort" if f_abort is None else f"abort ({f_abort:g} N)"


def _cell(v: Any, fmt: str) -> str:
  if isinstance(v, str):
    return v
  if v is None or (isinstance(v, float) and math.isnan(v)):
    return "-"
  return fmt.format(v)


def run_table(rows: Sequence[tuple[str, Mapping[str, Any], float | None]]) -> str:
  """Markdown table of (profile, metrics, f_abort N) rows, then a legend: one line per column,
  "-" for a value that does not exist (CT of a run that did not succeed)."""
  heads = ["profile"] + [h for _, h, _, _ in COLUMNS]
  lines = [" | ".join(heads), " | ".join("---" for _ in heads)]
  for name, m, f_abort in rows:
    cells = [name]
    for key, _, fmt, _ in COLUMNS:
      v = m[key]
      cells.append(outcome_label(v, f_abort) if key == "outcome" and isinstance(v, str)
                   else _cell(v, fmt))
    lines.append(" | ".join(cells))
  legend = "; ".join(f"{h}: {text}" for _, h, _, text in COLUMNS)
  return "\n".join(lines) + f"\nlegend: {legend}; -: none (no success, no value)."


def summary_row(rows: Sequence[Mapping[str, Any]], f_abort: float | None = None) -> dict:
  """A row of ``run_table`` over instances: the outcome as the success rate (Wilson 95 %) and
  the aborts and timeouts, then the means of the metrics over the finite values."""
  n = len(rows)
  k = sum(r["outcome"] == "success" for r in rows)
  lo, hi = stats.wilson(k, n)
  e = sum(r["outcome"] == "error" for r in rows)
  t = sum(r["outcome"] == "timeout" for r in rows)
  out = {"outcome": f"{k}/{n} success [95 % CI {lo:.2f}, {hi:.2f}]"
         + (f", {e} {outcome_label('error', f_abort)}" if e else "")
         + (f", {t} timeout" if t else "")}
  for key in ("ct", "ed", "f_avg", "f_avg_true", "f_peak", "dx_max", "n_bounces", "t_bounce"):
    vals = np.array([r[key] for r in rows], float)
    vals = vals[np.isfinite(vals)]
    out[key] = float(vals.mean()) if vals.size else float("nan")
  out["n_bounces"] = round(out["n_bounces"], 1) if math.isfinite(out["n_bounces"]) else 0
  out["errors"] = sum(r["outcome"] == "error" for r in rows)
  out["timeouts"] = sum(r["outcome"] == "timeout" for r in rows)
  return out

