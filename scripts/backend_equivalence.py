"""The C backend's equivalence sweep (issue 25): one sweep config run on MJX and on MuJoCo C,
compared instance by instance against MJX's own sensitivity, by the wall window's criterion.

  python scripts/backend_equivalence.py examples/backend_equivalence_cpu.toml --out runs/beq

Runs the config four times, each an ordinary sweep folder (an interrupted run resumes):
``mjx`` (backend "mjx"), ``c`` (backend "c"), and ``shift+`` / ``shift-``, MJX with every
start moved across the channel by +-``--shift`` (1 um). MuJoCo C integrates in float64 and
MJX in float32, so the two differ by rounding from the first step; where the peg grazes a
wall such rounding can switch a contact and the planner's thresholds can turn it into
another outcome, as a 1 um shift does on MJX itself (scripts/window_equivalence.py).

Pass (exit 0), the criterion of ``equivalence.passed``: the C backend changes no more
outcomes than either 1 um shift does, and over the instances that every run completes and
no shift changes, no metric differs from MJX's by more than under the shifts (or the
tolerances of ``equivalence.TOLERANCE``). Writes OUT/equivalence.md.

``--spread``: the criterion ``equivalence.passed_spread`` (registered before seed 26 ran,
docs/BENCHMARKS.md): two more MJX runs, ``shift+half`` / ``shift-half`` (+-0.5 um), and C held
to the largest of the four probes' outcome counts and metric differences; the exit status is
its verdict.

``--rate``: the criterion ``equivalence.passed_rate`` (registered before seed 27 ran, at GPU
scale: examples/backend_equivalence_panda_elliptic_seed27_gpu.toml): the four probes of
``--spread``, a 95 % bound on C's rate of changed outcomes against theirs, the metrics'
quantiles. ``--together``: the MJX runs asked for as one batch (``sweep.run_together``; for
a GPU, where five times the lanes cost little more).

The entry point of ``mjx_explorer.study.equivalence.backend_main``.
"""

import sys

import mjx_explorer  # noqa: F401  (first: sets the XLA CPU flag before jax starts)
from mjx_explorer.study import equivalence

if __name__ == "__main__":
  sys.exit(equivalence.backend_main(sys.argv[1:], prog="scripts/backend_equivalence.py"))
