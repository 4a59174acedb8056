"""Where do the C backend and MJX part? One sweep instance on both, side by side (issue 25).

  python scripts/backend_diverge.py examples/backend_equivalence_panda_cpu.toml --index 0

The entry point of ``mjx_explorer.study.backend_probe``, whose docstring describes it in full.
"""

import os
import sys

if "--x64" in sys.argv[1:]:  # before jax starts: float64 from the first array on
  os.environ["JAX_ENABLE_X64"] = "1"

import mjx_explorer  # noqa: E402,F401  (first: sets the XLA CPU flag before jax starts)
from mjx_explorer.study import backend_probe  # noqa: E402

if __name__ == "__main__":
  sys.exit(backend_probe.diverge_main(sys.argv[1:], prog="scripts/backend_diverge.py"))
