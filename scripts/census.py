"""Failure census of the planner, paper vs robust comparison, and replay of single instances.

  python scripts/census.py census  --out runs/census           # paper planner, traced
  python scripts/census.py compare --out runs/compare          # paper vs robust, fresh seeds
  python scripts/census.py replay  --case '{"maze": "l_corner", ...}' --png docs/x.png
  python scripts/census.py reclassify runs/census

The entry point of ``mjx_explorer.viz.census`` (the command line; the runs are
``study/census_run.py``, the cases, classes and tables ``study/census.py``).
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer.viz import census

if __name__ == "__main__":
  sys.exit(census.main(sys.argv[1:], prog="scripts/census.py"))
