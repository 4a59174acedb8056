"""The wall window's equivalence sweep: one sweep config run with the full scene and with a
K-slot window, compared instance by instance against the full scene's own sensitivity.

  python scripts/window_equivalence.py examples/window_equivalence_cpu.toml --out runs/weq

Runs the config four times, each an ordinary sweep folder (an interrupted run resumes):
``full`` (window 0), ``window`` (K slots), and ``shift+`` / ``shift-``, the full scene with
every start moved across the channel by +-``--shift`` (1 um: every lateral offset moves by
the same amount, since the sweep draws lateral = lo + u (hi - lo) and both ends move).

Why the shifts: with K below the maze's wall count the solver's sums run over fewer contact
rows, so the two scenes differ by float rounding (with K at least the wall count they are
the same model, bit-identical over the first seconds: tests/test_window.py). Where the peg grazes a wall at |dist| ~ 1e-8 m, such
rounding switches a contact on or off, and the planner's thresholds can turn that into
another outcome: the same happens to the full scene under a 1 um shift. An instance whose
full-scene outcome changes under either shift is *rounding-sensitive*; the window is held
to a smaller perturbation than a 1 um shift.

Pass (exit 0): no refresh overflowed; the window changes no more outcomes than either 1 um
shift does; and over the instances every run completes that are not rounding-sensitive, no
metric differs from the full scene by more than under the shifts (or the tolerances of
``tests/test_window.py``, whichever is larger). The instances the window changes that no
shift changed are listed. Writes OUT/equivalence.md.
"""

from __future__ import annotations

import mjx_explorer  # noqa: F401  (first: sets the XLA CPU flag before jax starts)

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from mjx_explorer.study import configs, results, sweep

TOLERANCE = {"ct": 0.05, "ed": 0.005, "f_avg": 0.3, "dx_max": 0.003}
"""Largest accepted |full - windowed| per metric (s, m, N, m), over robust instances."""

RUNS = ("full", "window", "shift+", "shift-")


def _sorted(table: dict) -> dict:
  order = np.argsort(table["index"])
  return {k: v[order] for k, v in table.items()}


def compare(tables: dict[str, dict]) -> dict:
  """Per-instance comparison of the four runs' results tables (``results.read_table``)."""
  t = {k: _sorted(v) for k, v in tables.items()}
  f = t["full"]
  for k, v in t.items():
    assert np.array_equal(f["index"], v["index"]), f"{k}: the folders hold other instances"
  sensitive = (f["outcome"] != t["shift+"]["outcome"]) | (f["outcome"] != t["shift-"]["outcome"])
  differs = f["outcome"] != t["window"]["outcome"]
  complete = np.all([v["outcome"] == "success" for v in t.values()], axis=0) & ~sensitive

  def diffs(other: str) -> dict[str, float]:
    return {m: float(np.max(np.abs(f[m][complete] - t[other][m][complete]), initial=0.0))
            for m in TOLERANCE}

  return {"n": int(len(f["index"])),
          "sensitive": [int(i) for i in f["index"][sensitive]],
          "window_differs": [int(i) for i in f["index"][differs]],
          "robust_differs": [int(i) for i in f["index"][differs & ~sensitive]],
          "shift_counts": [int(np.sum(f["outcome"] != t[k]["outcome"]))
                           for k in ("shift+", "shift-")],
          "complete": int(complete.sum()),
          "max_diff": {k: diffs(k) for k in ("window", "shift+", "shift-")},
          "overflow": int(np.nansum(t["window"]["window_overflow"])),
          "outcomes": {str(o): int(np.sum(f["outcome"] == o)) for o in np.unique(f["outcome"])}}


def within(cmp: dict, metric: str) -> bool:
  """The window moved ``metric`` no further than either shift did, or than its tolerance."""
  d = cmp["max_diff"]
  return d["window"][metric] <= max(d["shift+"][metric], d["shift-"][metric], TOLERANCE[metric])


def passed(cmp: dict) -> bool:
  """0 overflows, and the window changes no more outcomes than the gentler 1 um shift, and
  moves no metric further than the shifts do (over the robust instances all complete)."""
  return (cmp["overflow"] == 0 and len(cmp["window_differs"]) <= min(cmp["shift_counts"])
          and all(within(cmp, m) for m in TOLERANCE))


def metric_rows(cmp: dict) -> str:
  """The report's table rows: per metric, the variant's largest difference, the shifts',
  the tolerance and whether the variant stays within them (also the C backend's report)."""
  d = cmp["max_diff"]
  return "\n".join(
      f"| {m} | {d['window'][m]:.3g} | {max(d['shift+'][m], d['shift-'][m]):.3g} | "
      f"{TOLERANCE[m]:g} | {'ok' if within(cmp, m) else 'EXCEEDED'} |"
      for m in TOLERANCE)


def report(cfg, k: int, every: int, shift: float, cmp: dict, seconds: dict) -> str:
  rows = metric_rows(cmp)
  return (
      f"# Window equivalence: {cfg.source}\n\n"
      f"{cmp['n']} instances ({cfg.robot}, mazes {', '.join(cfg.mazes)}), full scene against "
      f"a {k}-slot window refreshed every {every} steps, and the full scene with every start "
      f"shifted by +-{shift * 1e6:g} um. Outcomes of the full scene: {cmp['outcomes']}.\n\n"
      f"- Window overflows: {cmp['overflow']}.\n"
      f"- Rounding-sensitive instances (the full scene's outcome changes under a shift): "
      f"{len(cmp['sensitive'])} {cmp['sensitive'] or ''}.\n"
      f"- The window's outcome differs on {len(cmp['window_differs'])} instances "
      f"{cmp['window_differs'] or ''}; on instances that are not rounding-sensitive: "
      f"{len(cmp['robust_differs'])} {cmp['robust_differs'] or ''}.\n"
      f"- Outcomes changed by the window: {len(cmp['window_differs'])} of {cmp['n']}; by "
      f"the +1 um shift: {cmp['shift_counts'][0]}; by the -1 um shift: "
      f"{cmp['shift_counts'][1]}.\n"
      f"- **{'PASS' if passed(cmp) else 'FAIL'}** (0 overflows, no more outcomes changed "
      "than by either shift, no metric moved further than by the shifts or the tolerance).\n"
      f"- Wall time (compile included): " +
      ", ".join(f"{r} {seconds[r]:.0f} s" for r in RUNS) + ".\n\n"
      f"Largest difference from the full scene over the {cmp['complete']} robust instances "
      "every run completes:\n\n"
      "| metric | window | 1 um shift | tolerance | window within shift or tolerance |\n"
      "|---|---:|---:|---:|---|\n"
      + rows + "\n")


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("config")
  p.add_argument("--out", default="runs/window_equivalence")
  p.add_argument("--window", type=int, default=8)
  p.add_argument("--window-every", type=int, default=20)
  p.add_argument("--shift", type=float, default=1e-6, help="start shift of the floor runs, m")
  args = p.parse_args(argv)
  base = configs.load_sweep(args.config)
  out = Path(args.out)
  lo, hi = base.lateral
  variants = {
      "full": dataclasses.replace(base, window=0),
      "window": dataclasses.replace(base, window=args.window, window_every=args.window_every),
      "shift+": dataclasses.replace(base, window=0, lateral=(lo + args.shift, hi + args.shift)),
      "shift-": dataclasses.replace(base, window=0, lateral=(lo - args.shift, hi - args.shift)),
  }
  seconds = {}
  for label in RUNS:
    t0 = time.time()
    print(f"{label}: {base.instances} instances", flush=True)
    sweep.run(variants[label], out / label, quiet=True)
    seconds[label] = time.time() - t0
  cmp = compare({r: results.read_table(out / r / "results.csv") for r in RUNS})
  text = report(base, args.window, args.window_every, args.shift, cmp, seconds)
  (out / "equivalence.md").write_text(text)
  print(text)
  return 0 if passed(cmp) else 1


if __name__ == "__main__":
  sys.exit(main())
