"""Summaries of study results: success rates (Wilson 95 %), distributions, Markdown tables.

``group`` is the one success/error/timeout summary of a set of rows (sweep marginals, the
``run`` command's batches); ``markdown_table`` the one table writer; ``jsonable`` the one
strict-JSON cleanup (NaN -> null, numpy scalars -> Python).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from mjx_explorer.study import stats
from mjx_explorer.study.configs import SweepConfig


def dist(vals: Sequence[float]) -> dict:
  """mean, median, p10, p90 and n of the finite values."""
  a = np.asarray(vals, float)
  a = a[np.isfinite(a)]
  if not a.size:
    return {"n": 0, "mean": math.nan, "median": math.nan, "p10": math.nan, "p90": math.nan}
  return {"n": int(a.size), "mean": float(a.mean()), "median": float(np.median(a)),
          "p10": float(np.percentile(a, 10)), "p90": float(np.percentile(a, 90))}


def group(rows: Sequence[dict]) -> dict:
  """n, successes, rate with its Wilson 95 % interval, errors, timeouts, mean F_avg and CT."""
  k = sum(r["outcome"] == "success" for r in rows)
  lo, hi = stats.wilson(k, len(rows))
  return {"n": len(rows), "success": k, "rate": k / len(rows) if rows else math.nan,
          "ci95": [lo, hi], "errors": sum(r["outcome"] == "error" for r in rows),
          "timeouts": sum(r["outcome"] == "timeout" for r in rows),
          "f_avg_mean": dist([float(r["f_avg"]) for r in rows])["mean"],
          "ct_mean": dist([float(r["ct"]) for r in rows])["mean"],
          **{f"{k}_mean": dist([float(r.get(k, "nan")) for r in rows])["mean"]
             for k in ENERGY_KEYS}}


ENERGY_KEYS = ("f_peak", "e_injected", "nonpassive_share", "limited_share")
"""Also averaged by ``group`` where the rows have them (the passivity observer, issue 18)."""


def replay_command(csv_path: Path | str, index: int) -> str:
  return f"mjx-explorer run --replay {csv_path}:{index}"


def summarize(config: SweepConfig, rows: Sequence[dict], csv_path: Path | str) -> dict:
  """Statistics of a finished sweep from its results rows (text cells, as read).

  Returns: overall (n, success, rate, ci95 (Wilson 95 %), errors, timeouts); distributions of
  ct (s, successes), ed (m) and f_avg (N); marginals per grid value and per maze entry of
  the config (``gen:*`` groups its generated mazes); failures (index, maze, outcome, the
  varied params) and the replay command.
  """
  overall = group(rows)
  dists = {k: dist([float(r[k]) for r in rows]) for k in ("ct", "ed", "f_avg")}
  marg: dict[str, list] = {}
  by_cell = [config.cell(int(r["cell"])) for r in rows]
  for name, values in config.grid:
    marg[name] = [dict(value=v, **group([r for r, (combo, _) in zip(rows, by_cell)
                                         if combo[name] == v])) for v in values]
  marg["maze"] = [dict(value=m, **group([r for r, (_, mz) in zip(rows, by_cell) if mz == m]))
                  for m in config.mazes]
  varied = [k for k, _ in config.grid if k != "profile"] + [k for k, _ in config.random]
  failures = []
  for r, (combo, _) in zip(rows, by_cell):
    if r["outcome"] != "success":
      p = {k: float(r[k]) for k in varied}
      if "profile" in combo:
        p = {"profile": combo["profile"], **p}
      failures.append({"index": int(r["index"]), "maze": r["maze"], "outcome": r["outcome"],
                       "params": p})
  return {"name": config.name, "config_hash": config.hash, "results": str(csv_path),
          "overall": overall, "distributions": dists, "marginals": marg, "failures": failures,
          "replay": replay_command(csv_path, failures[0]["index"]) if failures else None}


def num(x: Any, fmt: str = "{:.3g}") -> str:
  """``fmt`` of a number; ``-`` for None and NaN."""
  return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def rate_text(g: dict) -> str:
  lo, hi = (num(x, "{:.2f}") for x in g["ci95"])
  return f"{g['success']}/{g['n']} = {num(g['rate'], '{:.2f}')} [{lo}, {hi}]"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]],
                   cell: Callable[[Any], str] = str, sep: str = "| --- ") -> list[str]:
  """Lines of a Markdown table: the header, the rule (``sep`` per column), one line a row."""
  lines = ["| " + " | ".join(header) + " |", sep * len(header) + "|"]
  return lines + ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]


def summary_markdown(s: dict, max_failures: int = 50) -> str:
  """The summary as Markdown (what summary.md holds and the CLI prints)."""
  o = s["overall"]
  lines = [f"# Sweep {s['name']}", "",
           f"success {rate_text(o)} (Wilson 95 %); aborts {o['errors']}, timeouts "
           f"{o['timeouts']}", "",
           "success: the peg crossed the exit line; abort (outcome \"error\" in results.csv): "
           "the sensed force exceeded f_abort (60 N by default), the FSM's safety stop; "
           "timeout: neither within the duration.", ""]
  lines += markdown_table(
      ("metric", "n", "mean", "median", "p10", "p90"),
      [(label, d["n"], *(num(d[k]) for k in ("mean", "median", "p10", "p90")))
       for key, label in (("ct", "CT (s, successes)"), ("ed", "ED (m)"), ("f_avg", "F_avg (N)"))
       for d in [s["distributions"][key]]])
  for name, groups in s["marginals"].items():
    lines += ["", f"## by {name}", ""]
    lines += markdown_table(
        (name, "n", "success [95 % CI]", "aborts", "timeouts", "mean F_avg (N)", "mean CT (s)",
         "mean injected (mJ)", "tank-limited steps"),
        [(g["value"] if isinstance(g["value"], str) else f"{g['value']:g}", g["n"],
          rate_text(g), g["errors"], g["timeouts"], num(g["f_avg_mean"]), num(g["ct_mean"]),
          num(1e3 * g["e_injected_mean"]), num(g["limited_share_mean"], "{:.2%}"))
         for g in groups])
  fails = s["failures"]
  lines += ["", f"## failures ({len(fails)})", ""]
  if fails:
    lines += markdown_table(("index", "maze", "outcome", "params"), [
        (f["index"], f["maze"], "abort" if f["outcome"] == "error" else f["outcome"], ", ".join(
            f"{k}={v}" if isinstance(v, str) else f"{k}={v:.4g}" for k, v in f["params"].items()))
        for f in fails[:max_failures]])
    if len(fails) > max_failures:
      lines.append(f"\n... and {len(fails) - max_failures} more (outcome column of the results)")
    lines += ["", f"replay one: `{s['replay']}`"]
  else:
    lines.append("none")
  return "\n".join(lines) + "\n"


def jsonable(x: Any) -> Any:
  """NaN and +-inf -> None and numpy scalars -> Python, recursively (strict JSON)."""
  if isinstance(x, np.generic):
    x = x.item()
  if isinstance(x, float):
    return x if math.isfinite(x) else None  # JSON has no NaN, Infinity
  if isinstance(x, dict):
    return {k: jsonable(v) for k, v in x.items()}
  if isinstance(x, (list, tuple)):
    return [jsonable(v) for v in x]
  return x
