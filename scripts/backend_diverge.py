"""Where do the C backend and MJX part? One sweep instance on both, side by side (issue 25).

  python scripts/backend_diverge.py examples/backend_equivalence_panda_cpu.toml --index 0

Runs instance ``--index`` of a sweep config on MJX and on the C backend with every step
traced, and prints: the outcome and metrics of each; the first time the tcp positions part
by more than 1e-5, 1e-4, 1e-3 m; and then, along MJX's own trajectory, the one-step physics
of MuJoCo C from MJX's state (qpos, qvel, ctrl, qfrc_applied, the warm start) against MJX's
next state, in free space and in contact: how far each step's qacc and qfrc_constraint
differ, and in which direction (the tcp's sliding direction against the wall).

``--c-iterations N`` / ``--c-ls-iterations N`` / ``--c-tolerance X`` / ``--c-ls-tolerance X``
set the C models' solver options (``backend_c.C_OPTION_NAMES``); ``--mjx-iterations N``
sets both backends' ``SceneConfig.solver_iterations`` and ``ls_iterations``; ``--x64``
runs MJX in float64 (jax_enable_x64). ``--json FILE`` keeps the numbers.

The entry point of ``mjx_explorer.study.backend_probe.diverge``.
"""

import os
import sys

if "--x64" in sys.argv[1:]:  # before jax starts: float64 from the first array on
  os.environ["JAX_ENABLE_X64"] = "1"

import mjx_explorer  # noqa: E402,F401  (first: sets the XLA CPU flag before jax starts)
from mjx_explorer.study import backend_probe  # noqa: E402

if __name__ == "__main__":
  sys.exit(backend_probe.diverge_main(sys.argv[1:], prog="scripts/backend_diverge.py"))
