"""The tables of docs/PASSIVITY.md from a tank sweep's results.csv (issue 18).

One row per combination of the varied fields (tank, tank_share, variant, profile where
varied) and maze group: success with its Wilson 95 % interval, aborts (error), timeouts,
mean F_avg and F_peak (N, estimated), mean injected energy (mJ), share of non-passive steps,
largest passivity-observer deficit (mJ, max over the rows), share of tank-limited steps.

  python scripts/passivity_tables.py runs/tank_cpu/results.csv [--by-maze]
"""

from __future__ import annotations

import argparse
import csv
from itertools import groupby

import numpy as np

from mjx_explorer.study import stats
from mjx_explorer.study import summary

FIELDS = ("profile_k", "tank", "tank_share", "variant")


def key(r: dict, by_maze: bool) -> tuple:
  prof = {"1000/1000": "high", "300/300": "low", "1000/300": "self-tuning"}.get(
      f"{float(r['k_max']):g}/{float(r['k_min']):g}", f"k {r['k_max']}/{r['k_min']}")
  maze = ("gen:*" if r["maze"].startswith("gen:") else r["maze"]) if by_maze else "all"
  return (maze, prof, float(r["tank"]), float(r["tank_share"]), float(r["variant"]))


def table(rows: list[dict], by_maze: bool) -> str:
  rows = sorted(rows, key=lambda r: key(r, by_maze))
  out = []
  for k, grp in groupby(rows, key=lambda r: key(r, by_maze)):
    g = list(grp)
    n = len(g)
    ok = sum(r["outcome"] == "success" for r in g)
    lo, hi = stats.wilson(ok, n)
    f = lambda c: np.array([float(r[c]) for r in g])  # noqa: E731
    out.append((k[0], k[1], f"{k[2]:g}", f"{k[3]:g}", "paper" if k[4] == 0 else "robust", n,
                f"{ok}/{n} = {ok / n:.2f} [{lo:.2f}, {hi:.2f}]",
                sum(r["outcome"] == "error" for r in g), sum(r["outcome"] == "timeout" for r in g),
                f"{f('f_avg').mean():.2f}", f"{f('f_peak').mean():.1f}",
                f"{1e3 * f('e_injected').mean():.2f}", f"{1e3 * f('e_wanted').mean():.2f}",
                f"{f('nonpassive_share').mean():.2%}", f"{1e3 * f('po_deficit').max():.3f}",
                f"{f('limited_share').mean():.2%}", int((f("limited_share") > 0).sum())))
  head = ("maze", "profile", "tank", "tank_share", "planner", "n", "success [95 % CI]", "aborts",
          "timeouts", "F_avg (N)", "F_peak (N)", "injected (mJ)", "asked (mJ)",
          "non-passive steps", "max deficit (mJ)", "tank-limited steps", "rows limited")
  return "\n".join(summary.markdown_table(head, out))


def main() -> None:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("results")
  ap.add_argument("--by-maze", action="store_true")
  args = ap.parse_args()
  # A plain reader: the tables read any version's columns by name.
  with open(args.results, newline="", encoding="utf-8") as f:
    rows = list(csv.DictReader(f))
  print(table(rows, args.by_maze))


if __name__ == "__main__":
  main()
