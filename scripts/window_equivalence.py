"""The wall window's equivalence sweep: one sweep config run with the full scene and with a
K-slot window, compared instance by instance against the full scene's own sensitivity.

  python scripts/window_equivalence.py examples/window_equivalence_cpu.toml --out runs/weq

The entry point of ``mjx_explorer.study.equivalence``, whose docstring describes it in full.
"""

import sys

import mjx_explorer  # noqa: F401  (first: sets the XLA CPU flag before jax starts)
from mjx_explorer.study import equivalence

if __name__ == "__main__":
  sys.exit(equivalence.window_main(sys.argv[1:], prog="scripts/window_equivalence.py"))
