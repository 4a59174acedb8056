"""Experiments 2 and 3 of the paper from validation sweeps (a results table per scene): per
maze and profile, success with its Wilson 95 % interval, aborts, dx_max over all starts and
over the successes, F_avg, beside the paper's outcome (docs/FACTS.md). Used by
scripts/validation_table.py and by the generated tables of docs/FIDELITY.md.
"""

from __future__ import annotations

import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.study import stats

HEADER = ["| scene | maze | profile | success [95 % CI] | aborts | dx_max all (m) | "
          "dx_max successes (m) | F_avg (N) | paper |", "|---|---|---|---|---|---|---|---|---|"]

PAPER = {("maze1_cluttered", "high"): "abort (> 60 N)", ("maze1_cluttered", "low"): "abort, dx_max ~0.07",
         ("maze1_cluttered", "self-tuning"): "success", ("maze2", "self-tuning"): "success, dx_max ~0.04",
         ("maze3", "self-tuning"): "success, dx_max ~0.06"}


def rows_of(label: str, t) -> list[str]:
  """The table rows of one scene from its results (``results.read_table``'s columns)."""
  f = lambda v: "-" if not np.isfinite(v) else f"{v:.3f}"
  out = []
  for maze in ("maze1_cluttered", "maze2", "maze3"):
    for profile, p in params_lib.PROFILES.items():
      m = (t["maze"] == maze) & (t["k_max"] == p["k_max"]) & (t["k_min"] == p["k_min"])
      ok = t["outcome"][m] == "success"
      k, n = int(ok.sum()), int(m.sum())
      lo, hi = stats.wilson(k, n)
      dx, fa = t["dx_max"][m], t["f_avg"][m]
      out.append(f"| {label} | {maze} | {profile} | {k}/{n} [{lo:.2f}, {hi:.2f}] | "
                 f"{int((t['outcome'][m] == 'error').sum())} | {f(np.mean(dx))} | "
                 f"{f(np.mean(dx[ok])) if ok.any() else '-'} | {np.mean(fa):.1f} | "
                 f"{PAPER.get((maze, profile), '(not reported)')} |")
  return out


