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


import mjx_explorer  # noqa: F401
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import effects
from mjx_explorer.study import sweep

factors, profile_mask, cell, table, markdown = (
    effects.factors, effects.profile_mask, effects.cell, effects.table, effects.markdown)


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
