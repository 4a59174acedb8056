"""Per maze and profile, with intervals, beside the paper: ledger hypothesis H12 (issue 24,
docs/FIDELITY.md: the clutter as the paper shows it, ``examples/clutter_dense_*.toml``) and
the validation of a scene on experiments 2 and 3 (``examples/validate_zeta08_panda_cpu.toml``),
from a results table per scene. Per maze and profile: success with its Wilson 95 % interval,
aborts, and the means of F_avg, dx_max and F_peak with Student-t 95 % intervals over the
starts, the mean time of the aborts, beside the paper's observation (Kato et al. 2022,
Sec. IV, Figs. 6-9; docs/FACTS.md). Where the rows hold the contact-time reading of F_avg
(``f_avg_contact`` and ``contact_share``, FIDELITY.md H14) the table gains its two columns.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as scipy_stats

from mjx_explorer import params as params_lib
from mjx_explorer.study import stats

HEADER = ["| scene | maze | profile | success [95 % CI] | aborts (mean t, s) | F_avg (N) | "
          "dx_max (m) | F_peak (N) | paper |", "|---|---|---|---|---|---|---|---|---|"]
CONTACT = ("f_avg_contact", "contact_share")
"""H14's columns, shown after F_avg where a results table holds them."""


def header(t, contact: bool | None = None) -> list[str]:
  """The table's header; ``contact``: with H14's columns (None: where ``t`` holds them)."""
  if not (has_contact(t) if contact is None else contact):
    return list(HEADER)
  return [HEADER[0].replace("| F_avg (N) |", "| F_avg (N) | F_avg contact (N) | contact share |"),
          HEADER[1] + "---|---|"]

PAPER = {
    ("maze1", "high"): "success, F_avg 23 N, dx_max ~0.04",
    ("maze1", "low"): "success, F_avg 18 N, dx_max ~0.10",
    ("maze1", "self-tuning"): "success, F_avg 11 N, dx_max ~0.04",
    ("maze1_cluttered_dense", "high"): "abort: forces 'increased gradually' to 60 N",
    ("maze1_cluttered_dense", "low"): "abort (> 60 N) after Bouncing at t ~ 8 s, dx_max ~0.07",
    ("maze1_cluttered_dense", "self-tuning"): "success, forces lowest",
}
PAPER[("maze1_cluttered", "high")] = PAPER[("maze1_cluttered_dense", "high")]
PAPER[("maze1_cluttered", "low")] = PAPER[("maze1_cluttered_dense", "low")]
PAPER[("maze1_cluttered", "self-tuning")] = PAPER[("maze1_cluttered_dense", "self-tuning")]
PAPER[("maze2", "self-tuning")] = "success, dx_max ~0.04"
PAPER[("maze3", "self-tuning")] = "success, dx_max ~0.06"
MAZES = ("maze1", "maze1_cluttered", "maze1_cluttered_dense", "maze2", "maze3")


def mean_ci(x: np.ndarray, digits: int) -> str:
  """``mean [lo, hi]``: the Student-t 95 % interval of the mean; one value: the value; none: -."""
  x = np.asarray(x, float)
  x = x[np.isfinite(x)]
  if not len(x):
    return "-"
  m = float(np.mean(x))
  if len(x) < 2:
    return f"{m:.{digits}f}"
  half = float(scipy_stats.t.ppf(0.975, len(x) - 1) * np.std(x, ddof=1) / math.sqrt(len(x)))
  return f"{m:.{digits}f} [{m - half:.{digits}f}, {m + half:.{digits}f}]"


def has_contact(t) -> bool:
  """Whether a results table holds the contact-time reading (H14)."""
  return all(c in t for c in CONTACT)


def rows_of(label: str, t, contact: bool | None = None) -> list[str]:
  """The table rows of one scene from its results (``results.read_table``'s columns): every
  maze of ``MAZES`` it holds, the three profiles each; ``contact``: with H14's columns
  (None: where ``t`` holds them)."""
  out = []
  contact = has_contact(t) if contact is None else contact
  for maze in MAZES:
    if not np.any(t["maze"] == maze):
      continue
    for profile, p in params_lib.PROFILES.items():
      m = (t["maze"] == maze) & (t["k_max"] == p["k_max"]) & (t["k_min"] == p["k_min"])
      ok = t["outcome"][m] == "success"
      k, n = int(ok.sum()), int(m.sum())
      lo, hi = stats.wilson(k, n)
      abort = t["outcome"][m] == "error"
      ends = t["duration"][m][abort]
      aborts = f"{int(abort.sum())}" + (f" ({np.mean(ends):.1f})" if abort.any() else "")
      out.append(f"| {label} | {maze} | {profile} | {k}/{n} [{lo:.2f}, {hi:.2f}] | {aborts} | "
                 f"{mean_ci(t['f_avg'][m], 1)} | "
                 + (f"{mean_ci(t['f_avg_contact'][m], 1)} | {mean_ci(t['contact_share'][m], 2)} | "
                    if contact else "")
                 + f"{mean_ci(t['dx_max'][m], 3)} | "
                 f"{mean_ci(t['f_peak'][m], 1)} | {PAPER.get((maze, profile), '-')} |")
  return out
