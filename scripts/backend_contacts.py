"""Where MJX and MuJoCo C disagree on the peg's contacts, from the same states (issue 25).

  python scripts/backend_contacts.py TRACE.npz --wall-geom capsule --json OUT.json

The entry point of ``mjx_explorer.study.backend_probe``, whose docstring describes it in full.
"""

import sys

import mjx_explorer  # noqa: F401  (first: sets the XLA CPU flag before jax starts)
from mjx_explorer.study import backend_probe

if __name__ == "__main__":
  sys.exit(backend_probe.contacts_main(sys.argv[1:], prog="scripts/backend_contacts.py"))
