"""Where the explorer's overhead goes: XLA bytes and CPU time per stage of the control step.

  python scripts/bench_stages.py --robot panda --batch 64 --steps 200 --repeats 7 \\
      --json docs/bench/cpu_panda_stages.json --write docs/BENCHMARKS.md

The entry point of ``mjx_explorer.study.bench_stages`` (the driver and its documentation).
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer.study import bench_stages

if __name__ == "__main__":
  sys.exit(bench_stages.main())
