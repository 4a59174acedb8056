"""The C backend's equivalence sweep (issue 25): one sweep config run on MJX and on MuJoCo C,
compared instance by instance against MJX's own sensitivity, by the wall window's criterion.

  python scripts/backend_equivalence.py examples/backend_equivalence_cpu.toml --out runs/beq

Runs the config four times, each an ordinary sweep folder (an interrupted run resumes):
``mjx`` (backend "mjx"), ``c`` (backend "c"), and ``shift+`` / ``shift-``, MJX with every
start moved across the channel by +-``--shift`` (1 um). MuJoCo C integrates in float64 and
MJX in float32, so the two differ by rounding from the first step; where the peg grazes a
wall such rounding can switch a contact and the planner's thresholds can turn it into
another outcome, as a 1 um shift does on MJX itself (scripts/window_equivalence.py).

Pass (exit 0), the criterion of ``window_equivalence.passed``: the C backend changes no more
outcomes than either 1 um shift does, and over the instances that every run completes and
no shift changes, no metric differs from MJX's by more than under the shifts (or the
tolerances of ``window_equivalence.TOLERANCE``). Writes OUT/equivalence.md.
"""

from __future__ import annotations

import mjx_explorer  # noqa: F401  (first: sets the XLA CPU flag before jax starts)

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import window_equivalence as weq
from mjx_explorer.study import configs, results, sweep

RUNS = ("mjx", "c", "shift+", "shift-")


def compare(tables: dict) -> dict:
  """``window_equivalence.compare`` with MJX as its reference and C as its variant."""
  return weq.compare({"full": tables["mjx"], "window": tables["c"],
                      "shift+": tables["shift+"], "shift-": tables["shift-"]})


def report(cfg, shift: float, cmp: dict, seconds: dict, command: str) -> str:
  rows = weq.metric_rows(cmp)
  return (
      f"# C backend equivalence: {cfg.source}\n\n"
      f"`{command}`\n\n"
      f"{cmp['n']} instances ({cfg.robot}, mazes {', '.join(cfg.mazes)}), MJX against the C "
      f"backend (MuJoCo C physics, the same JAX controller and planner), and MJX with every "
      f"start shifted by +-{shift * 1e6:g} um. Outcomes on MJX: {cmp['outcomes']}.\n\n"
      f"- Rounding-sensitive instances (MJX's outcome changes under a shift): "
      f"{len(cmp['sensitive'])} {cmp['sensitive'] or ''}.\n"
      f"- The C backend's outcome differs on {len(cmp['window_differs'])} instances "
      f"{cmp['window_differs'] or ''}; on instances that are not rounding-sensitive: "
      f"{len(cmp['robust_differs'])} {cmp['robust_differs'] or ''}.\n"
      f"- Outcomes changed by the C backend: {len(cmp['window_differs'])} of {cmp['n']}; by "
      f"the +1 um shift: {cmp['shift_counts'][0]}; by the -1 um shift: "
      f"{cmp['shift_counts'][1]}.\n"
      f"- **{'PASS' if weq.passed(cmp) else 'FAIL'}** (no more outcomes changed than by "
      "either shift, no metric moved further than by the shifts or the tolerance).\n"
      f"- Wall time (compile included): " +
      ", ".join(f"{r} {seconds[r]:.0f} s" for r in RUNS if r in seconds) + ".\n\n"
      f"Largest difference from MJX over the {cmp['complete']} robust instances every run "
      "completes:\n\n"
      "| metric | C backend | 1 um shift | tolerance | C within shift or tolerance |\n"
      "|---|---:|---:|---:|---|\n"
      + rows + "\n")


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("config")
  p.add_argument("--out", default="runs/backend_equivalence")
  p.add_argument("--shift", type=float, default=1e-6, help="start shift of the MJX runs, m")
  args = p.parse_args(argv)
  base = configs.load_sweep(args.config)
  out = Path(args.out)
  lo, hi = base.lateral
  variants = {
      "mjx": dataclasses.replace(base, window=0, backend="mjx"),
      "c": dataclasses.replace(base, window=0, backend="c"),
      "shift+": dataclasses.replace(base, window=0, backend="mjx",
                                    lateral=(lo + args.shift, hi + args.shift)),
      "shift-": dataclasses.replace(base, window=0, backend="mjx",
                                    lateral=(lo - args.shift, hi - args.shift)),
  }
  seconds = {}
  for label in RUNS:
    t0 = time.time()
    print(f"{label}: {base.instances} instances", flush=True)
    sweep.run(variants[label], out / label, quiet=True)
    seconds[label] = time.time() - t0
    print(f"  {seconds[label]:.0f} s", flush=True)
  cmp = compare({r: results.read_table(out / r / "results.csv") for r in RUNS})
  command = "python scripts/backend_equivalence.py " + " ".join(argv or sys.argv[1:])
  text = report(base, args.shift, cmp, seconds, command)
  (out / "equivalence.md").write_text(text)
  print(text)
  return 0 if weq.passed(cmp) else 1


if __name__ == "__main__":
  sys.exit(main())
