"""The C physics backend beside the MJX explorer, side by side (issue 25).

  python scripts/bench_backend_c.py --robot panda --batch 64 --steps 500 --repeats 5 \\
      --write docs/BENCHMARKS.md --label "CPU (2 cores)"

The entry point of ``mjx_explorer.study.bench_backend_c`` (the driver and its documentation).
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer.study import bench_backend_c

if __name__ == "__main__":
  sys.exit(bench_backend_c.main())
