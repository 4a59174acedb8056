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

The entry point of ``mjx_explorer.study.calibration_tables.sensitivity_main``.
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer.study import calibration_tables

if __name__ == "__main__":
  sys.exit(calibration_tables.sensitivity_main(sys.argv[1:], prog="scripts/sensitivity.py"))
