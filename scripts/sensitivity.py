"""Main-effect sensitivity table of the calibration factors (issue 16, docs/CALIBRATION.md).

Runs every sweep config of examples/sensitivity/ (one factor at two levels, the rest
nominal; nominal.toml is the shared baseline) in ONE process, so the one compiled program
(same scene, duration and chunk) serves them all, then writes the table: per factor, level
and profile, maze-1 success with its Wilson 95 % interval, F_avg, dx_max, CT and ED.
Each sweep resumes where it stopped (``study.sweep``), so a killed run loses one chunk.

  nice -n 10 python scripts/sensitivity.py [--configs examples/sensitivity] \
      [--out runs/sensitivity] [--table docs/calibration/sensitivity.md]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import mjx_explorer  # noqa: F401  (the XLA CPU flag before jax starts)
from mjx_explorer import params as params_lib
from mjx_explorer.study import configs as configs_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import stats
from mjx_explorer.study import sweep

PROFILES = tuple(params_lib.PROFILES)


def cell_stats(rows: dict[str, np.ndarray], mask: np.ndarray) -> dict:
  """Success (k, n, Wilson interval) and the means of the metrics over ``mask``."""
  ok = rows["outcome"][mask] == "success"
  k, n = int(ok.sum()), int(mask.sum())
  lo, hi = stats.wilson(k, n)
  mean = lambda name, sel=None: float(np.nanmean(rows[name][mask][sel])) if (
      sel is None or sel.any()) else float("nan")
  return {"k": k, "n": n, "lo": lo, "hi": hi, "f_avg": mean("f_avg"), "dx_max": mean("dx_max"),
          "ct": mean("ct", ok), "ed": mean("ed", ok),
          "errors": int((rows["outcome"][mask] == "error").sum())}


def factor_of(config: configs_lib.SweepConfig) -> str | None:
  names = [k for k, _ in config.grid if k != "profile"]
  return names[0] if names else None


def table(out: Path, configs: list[configs_lib.SweepConfig]) -> list[dict]:
  """One record per (factor, level, profile) from the sweeps' results.csv."""
  records = []
  for config in configs:
    rows = results_lib.read_table(out / config.name / "results.csv")
    factor = factor_of(config)
    levels = dict(config.grid).get(factor, ("nominal",)) if factor else ("nominal",)
    for level in levels:
      for profile in PROFILES:
        mask = rows["k_min"] == params_lib.PROFILES[profile]["k_min"]
        mask &= rows["k_max"] == params_lib.PROFILES[profile]["k_max"]
        if factor:
          mask &= np.isclose(rows[factor], float(level))
        records.append({"factor": factor or "nominal", "level": level, "profile": profile,
                        **cell_stats(rows, mask)})
  return records


def markdown(records: list[dict]) -> str:
  f = lambda v, d: "-" if not np.isfinite(v) else f"{v:.{d}f}"
  head = ("| factor | level | profile | success [95 % CI] | aborts | F_avg (N) | dx_max (m) | "
          "CT (s) | ED (m) |\n|---|---|---|---|---|---|---|---|---|\n")
  lines = [f"| {r['factor']} | {r['level']:g} | {r['profile']} | {r['k']}/{r['n']} "
           f"[{r['lo']:.2f}, {r['hi']:.2f}] | {r['errors']} | {f(r['f_avg'], 1)} | "
           f"{f(r['dx_max'], 3)} | {f(r['ct'], 1)} | {f(r['ed'], 2)} |"
           if r["factor"] != "nominal" else
           f"| nominal | - | {r['profile']} | {r['k']}/{r['n']} [{r['lo']:.2f}, {r['hi']:.2f}] | "
           f"{r['errors']} | {f(r['f_avg'], 1)} | {f(r['dx_max'], 3)} | {f(r['ct'], 1)} | "
           f"{f(r['ed'], 2)} |" for r in records]
  return head + "\n".join(lines) + "\n"


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--configs", default="examples/sensitivity")
  ap.add_argument("--out", default="runs/sensitivity")
  ap.add_argument("--table", default="docs/calibration/sensitivity.md")
  ap.add_argument("--only", nargs="*", help="config stems to run (default all)")
  ap.add_argument("--no-run", action="store_true", help="only write the table")
  args = ap.parse_args(argv)
  paths = sorted(Path(args.configs).glob("*.toml"), key=lambda p: (p.stem != "nominal", p.stem))
  if args.only:
    paths = [p for p in paths if p.stem in args.only]
  configs = [sweep.load_config(p) for p in paths]  # every config checked before any compute
  out = Path(args.out)
  for config in configs if not args.no_run else ():
    t0 = time.perf_counter()
    res = sweep.run(config, out / config.name, quiet=True)
    print(f"{config.name}: {'done' if res.complete else 'incomplete'} in "
          f"{time.perf_counter() - t0:.0f} s (programs {res.programs})", file=sys.stderr,
          flush=True)
  done = [c for c in configs if (out / c.name / "results.csv").exists()]
  text = markdown(table(out, done))
  Path(args.table).parent.mkdir(parents=True, exist_ok=True)
  Path(args.table).write_text(text, encoding="utf-8")
  print(text)
  return 0


if __name__ == "__main__":
  sys.exit(main())
