"""The wall window's equivalence sweep: one sweep config run with the full scene and with a
K-slot window, compared instance by instance against the full scene's own sensitivity.

  python scripts/window_equivalence.py examples/window_equivalence_cpu.toml --out runs/weq

Runs the config four times, each an ordinary sweep folder (an interrupted run resumes):
``full`` (window 0), ``window`` (K slots), and ``shift+`` / ``shift-``, the full scene with
every start moved across the channel by +-``--shift`` (1 um: every lateral offset moves by
the same amount, since the sweep draws lateral = lo + u (hi - lo) and both ends move).

Why the shifts: with K below the maze's wall count the solver's sums run over fewer contact
rows, so the two scenes differ by float rounding (with K at least the wall count they are
the same model, bit-identical over the first seconds: tests/test_window.py). Where the peg grazes a wall at |dist| ~ 1e-8 m, such
rounding switches a contact on or off, and the planner's thresholds can turn that into
another outcome: the same happens to the full scene under a 1 um shift. An instance whose
full-scene outcome changes under either shift is *rounding-sensitive*; the window is held
to a smaller perturbation than a 1 um shift.

Pass (exit 0): no refresh overflowed; the window changes no more outcomes than either 1 um
shift does; and over the instances every run completes that are not rounding-sensitive, no
metric differs from the full scene by more than under the shifts (or the tolerances of
``tests/test_window.py``, whichever is larger). The instances the window changes that no
shift changed are listed. Writes OUT/equivalence.md.

The entry point of ``mjx_explorer.study.equivalence.window_main``.
"""

import sys

import mjx_explorer  # noqa: F401  (first: sets the XLA CPU flag before jax starts)
from mjx_explorer.study import equivalence

if __name__ == "__main__":
  sys.exit(equivalence.window_main(sys.argv[1:], prog="scripts/window_equivalence.py"))
