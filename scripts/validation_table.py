"""Experiments 2 and 3 from validation sweeps (issue 16, docs/CALIBRATION.md).

Per scene (one results.csv each, examples/validate_cpu.toml run with --scene), maze and
profile: success with its Wilson 95 % interval, aborts, dx_max over all starts and over
the successes, F_avg; beside the paper's outcome (docs/FACTS.md).

  python scripts/validation_table.py nominal=runs/validate_nominal/results.csv \
      candidate3=runs/validate_candidate3/results.csv
"""

from __future__ import annotations

import sys
from pathlib import Path

import mjx_explorer  # noqa: F401
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import validation

rows_of, PAPER = validation.rows_of, validation.PAPER


def main(argv: list[str]) -> int:
  lines = list(validation.HEADER)
  for arg in argv:
    label, path = arg.split("=", 1)
    lines += rows_of(label, results_lib.read_table(Path(path)))
  print("\n".join(lines))
  return 0


if __name__ == "__main__":
  sys.exit(main(sys.argv[1:]))
