"""The wall window's equivalence sweep: one sweep config run with the full scene and with a
K-slot window, compared instance by instance.

  python scripts/window_equivalence.py examples/window_equivalence_cpu.toml --out runs/weq

Runs the config twice (``window = 0`` into OUT/full, ``window = K`` into OUT/window; each is
an ordinary sweep folder, so an interrupted run resumes), then reports per metric the largest
difference over all instances, the instances whose outcome differs and the overflow count,
and writes OUT/equivalence.md. Exit status 1 when an outcome differs or a refresh overflowed.
The tolerances are the ones ``tests/test_window.py`` states (the solver's sums run over other
slot orders, so trajectories differ by rounding that contact chatter can amplify).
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
"""Largest accepted |full - windowed| per metric (s, m, N, m), over instances both complete."""


def compare(full: dict, win: dict) -> dict:
  """Per-instance comparison of two results tables (``results.read_table``) of one sweep."""
  order_f, order_w = np.argsort(full["index"]), np.argsort(win["index"])
  f = {k: v[order_f] for k, v in full.items()}
  w = {k: v[order_w] for k, v in win.items()}
  assert np.array_equal(f["index"], w["index"]), "the two folders hold different instances"
  same = f["outcome"] == w["outcome"]
  both = same & (f["outcome"] == "success")
  diffs = {k: float(np.max(np.abs(f[k][both] - w[k][both]), initial=0.0)) for k in TOLERANCE}
  return {"n": int(len(same)), "outcome_mismatch": [int(i) for i in f["index"][~same]],
          "both_success": int(both.sum()), "max_diff": diffs,
          "overflow": int(np.nansum(w["window_overflow"])),
          "outcomes": {o: int(np.sum(f["outcome"] == o)) for o in np.unique(f["outcome"])}}


def report(cfg, k: int, every: int, cmp: dict, seconds: dict) -> str:
  rows = "\n".join(f"| {m} | {cmp['max_diff'][m]:.4g} | {TOLERANCE[m]:g} | "
                   f"{'ok' if cmp['max_diff'][m] <= TOLERANCE[m] else 'EXCEEDED'} |"
                   for m in TOLERANCE)
  return (f"# Window equivalence: {cfg.source}\n\n"
          f"{cmp['n']} instances ({cfg.robot}, mazes {', '.join(cfg.mazes)}), full scene "
          f"against a {k}-slot window refreshed every {every} steps. Outcomes of the full "
          f"scene: {cmp['outcomes']}. Outcome differs on {len(cmp['outcome_mismatch'])} "
          f"instances {cmp['outcome_mismatch'] or ''}; window overflows: {cmp['overflow']}. "
          f"Wall time: full {seconds['full']:.0f} s, windowed {seconds['window']:.0f} s "
          "(compile included).\n\n"
          f"Largest difference over the {cmp['both_success']} instances both complete:\n\n"
          "| metric | max abs difference | tolerance | |\n|---|---:|---:|---|\n" + rows + "\n")


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("config")
  p.add_argument("--out", default="runs/window_equivalence")
  p.add_argument("--window", type=int, default=8)
  p.add_argument("--window-every", type=int, default=20)
  args = p.parse_args(argv)
  base = configs.load_sweep(args.config)
  out = Path(args.out)
  seconds = {}
  for label, k in (("full", 0), ("window", args.window)):
    cfg = dataclasses.replace(base, window=k, window_every=args.window_every)
    t0 = time.time()
    print(f"{label}: {cfg.instances} instances, window {k}", flush=True)
    sweep.run(cfg, out / label, quiet=True)
    seconds[label] = time.time() - t0
  cmp = compare(results.read_table(out / "full" / "results.csv"),
                results.read_table(out / "window" / "results.csv"))
  text = report(base, args.window, args.window_every, cmp, seconds)
  (out / "equivalence.md").write_text(text)
  print(text)
  ok = not cmp["outcome_mismatch"] and cmp["overflow"] == 0
  return 0 if ok else 1


if __name__ == "__main__":
  sys.exit(main())
