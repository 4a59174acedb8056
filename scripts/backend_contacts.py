"""Where MJX and MuJoCo C disagree on the peg's contacts, from the same states (issue 25).

  python scripts/backend_contacts.py TRACE.npz --wall-geom capsule --json OUT.json

TRACE.npz: an MJX run's per-step states (``scripts/backend_diverge.py --cache``, instance
``--index`` of ``--config``, a scene without clutter slots). Every ``--every``-th state where
MuJoCo C's collision finds a peg contact is run through ``mjx.forward`` (float32, as the
explorer runs) and ``mj_forward`` (float64) on the same instance model with ``--wall-geom``
walls; a state is mismatched where the arm's qacc differs by more than 0.1 rad/s^2. Prints and
writes: the fraction mismatched, in how many of them only C (or only MJX) has a constraint
force on the arm, and up to 4 mismatched states' contacts (distance, position, normal) on both.

The entry point of ``mjx_explorer.study.backend_probe.contacts``.
"""

import sys

import mjx_explorer  # noqa: F401  (first: sets the XLA CPU flag before jax starts)
from mjx_explorer.study import backend_probe

if __name__ == "__main__":
  sys.exit(backend_probe.contacts_main(sys.argv[1:], prog="scripts/backend_contacts.py"))
