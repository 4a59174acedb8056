"""Throughput of the bare MJX step against the full explorer loop, side by side.

  python scripts/benchmark.py --robot panda --batch 1,16,64 --steps 500 \\
      --wall-geom capsule,box --write docs/BENCHMARKS.md --label "CPU (2 cores)"
  python scripts/benchmark.py --robot peg --profile-only --profile-batch 64 --repeats 7

The entry point of ``mjx_explorer.study.benchmark`` (the driver and its documentation).
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer.study import benchmark

if __name__ == "__main__":
  sys.exit(benchmark.main())
