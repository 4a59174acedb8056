"""Experiments 2 and 3 from validation sweeps (issue 16, docs/CALIBRATION.md).

Per scene (one results.csv each, examples/validate_cpu.toml run with --scene), maze and
profile: success with its Wilson 95 % interval, aborts, dx_max over all starts and over
the successes, F_avg; beside the paper's outcome (docs/FACTS.md).

  python scripts/validation_table.py nominal=runs/validate_nominal/results.csv \
      candidate3=runs/validate_candidate3/results.csv

The entry point of ``mjx_explorer.study.calibration_tables.validation_main``.
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer.study import calibration_tables

if __name__ == "__main__":
  sys.exit(calibration_tables.validation_main(sys.argv[1:], prog="scripts/validation_table.py"))
