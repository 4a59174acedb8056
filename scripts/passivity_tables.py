"""The tables of docs/PASSIVITY.md from a tank sweep's results.csv (issue 18).

One row per combination of the varied fields (tank, tank_share, variant, profile where
varied) and maze group: success with its Wilson 95 % interval, aborts (error), timeouts,
mean F_avg and F_peak (N, estimated), mean injected energy (mJ), share of non-passive steps,
largest passivity-observer deficit (mJ, max over the rows), share of tank-limited steps.

  python scripts/passivity_tables.py runs/tank_cpu/results.csv [--by-maze]

The entry point of ``mjx_explorer.study.passivity`` (docs/PASSIVITY.md).
"""

import sys

import mjx_explorer  # noqa: F401
from mjx_explorer.study import passivity

if __name__ == "__main__":
  sys.exit(passivity.tables_main(sys.argv[1:], prog="scripts/passivity_tables.py"))
