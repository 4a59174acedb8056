"""Main-effect table of a randomised sensitivity sweep (issue 16, docs/CALIBRATION.md).

examples/sensitivity_cpu.toml draws every factor of every instance uniformly from its
plausible range. For each factor this script splits the instances at the middle of the
factor's range (lower / upper half; the other factors vary over their whole ranges in
both halves, so the difference is the factor's main effect, averaged over the others)
and tabulates per half and profile: success with its Wilson 95 % interval, aborts, mean
F_avg and dx_max (all instances) and CT and ED (successes). The last column, the spread,
is the largest change of a profile's success rate between the halves; factors are
listed by it, largest first.

  python scripts/sensitivity.py [--results runs/sensitivity_cpu/results.csv] \
      [--config examples/sensitivity_cpu.toml] [--table docs/calibration/sensitivity.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import mjx_explorer  # noqa: F401
from mjx_explorer import params as params_lib
from mjx_explorer.study import configs as configs_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import stats
from mjx_explorer.study import sweep

PROFILES = tuple(params_lib.PROFILES)


def factors(config) -> dict[str, tuple[float, float]]:
  """The randomised factors of a sweep config: [random] and the [world] ranges."""
  out = dict(config.random)
  for k in configs_lib.WORLD_KEYS:
    r = getattr(config, k)
    if r is not None and r[0] < r[1]:
      out[k] = r
  return out


def profile_mask(rows, profile: str) -> np.ndarray:
  p = params_lib.PROFILES[profile]
  return (rows["k_max"] == p["k_max"]) & (rows["k_min"] == p["k_min"])


def cell(rows, mask) -> dict:
  ok = rows["outcome"][mask] == "success"
  k, n = int(ok.sum()), int(mask.sum())
  lo, hi = stats.wilson(k, n)
  mean = lambda m, sel: float(np.nanmean(rows[m][mask][sel])) if sel.any() else float("nan")
  every = np.ones(n, bool)
  return {"k": k, "n": n, "lo": lo, "hi": hi, "aborts": int((rows["outcome"][mask] == "error").sum()),
          "f_avg": mean("f_avg", every), "dx_max": mean("dx_max", every),
          "ct": mean("ct", ok), "ed": mean("ed", ok)}


def table(rows, facs: dict[str, tuple[float, float]]) -> list[tuple[str, float, list]]:
  out = []
  for name, (lo, hi) in facs.items():
    mid = 0.5 * (lo + hi)
    halves = []
    for label, sel in ((f"{lo:g}-{mid:.3g}", rows[name] < mid), (f"{mid:.3g}-{hi:g}", rows[name] >= mid)):
      halves.append((label, {p: cell(rows, sel & profile_mask(rows, p)) for p in PROFILES}))
    rate = lambda c: c["k"] / c["n"] if c["n"] else float("nan")
    spread = max(abs(rate(halves[1][1][p]) - rate(halves[0][1][p])) for p in PROFILES)
    out.append((name, spread, halves))
  return sorted(out, key=lambda t: -t[1])


def markdown(rows, entries) -> str:
  f = lambda v, d: "-" if not np.isfinite(v) else f"{v:.{d}f}"
  lines = ["| factor | half | profile | success [95 % CI] | aborts | F_avg (N) | dx_max (m) | "
           "CT (s) | ED (m) | spread |", "|---|---|---|---|---|---|---|---|---|---|"]
  for name, spread, halves in entries:
    for label, cells in halves:
      for p in PROFILES:
        c = cells[p]
        lines.append(f"| {name} | {label} | {p} | {c['k']}/{c['n']} [{c['lo']:.2f}, {c['hi']:.2f}] "
                     f"| {c['aborts']} | {f(c['f_avg'], 1)} | {f(c['dx_max'], 3)} | {f(c['ct'], 1)} "
                     f"| {f(c['ed'], 2)} | {spread:.2f} |")
  total = {p: cell(rows, profile_mask(rows, p)) for p in PROFILES}
  lines += ["", "All instances: " + "; ".join(
      f"{p} {c['k']}/{c['n']} [{c['lo']:.2f}, {c['hi']:.2f}]" for p, c in total.items())]
  return "\n".join(lines) + "\n"


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--config", default="examples/sensitivity_cpu.toml")
  ap.add_argument("--results", default="runs/sensitivity_cpu/results.csv")
  ap.add_argument("--table", default="docs/calibration/sensitivity.md")
  args = ap.parse_args(argv)
  config = sweep.load_config(args.config)
  rows = results_lib.read_table(Path(args.results))
  text = markdown(rows, table(rows, factors(config)))
  Path(args.table).parent.mkdir(parents=True, exist_ok=True)
  Path(args.table).write_text(text, encoding="utf-8")
  print(text)
  return 0


if __name__ == "__main__":
  sys.exit(main())
