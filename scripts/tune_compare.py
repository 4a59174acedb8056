"""Issue 28: the tuner's estimators at one simulation budget on held-out mazes, and the
quality of their gradients (mjx_explorer/study/tune_compare.py; docs/TUNING.md).

  # CPU scale (docs/tuning/compare_cpu): the peg, 4 training mazes, 3 seeds
  nice -n 10 python scripts/tune_compare.py run examples/tune_compare_cpu.toml \
      --seeds 0 1 2 --budget 24 --out docs/tuning/compare_cpu
  # the tables from the committed raw data
  python scripts/tune_compare.py render docs/tuning/compare_cpu

The entry point of ``mjx_explorer.study.tune_compare_run``.
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer.study import tune_compare_run

if __name__ == "__main__":
  sys.exit(tune_compare_run.main(sys.argv[1:], prog="scripts/tune_compare.py"))
