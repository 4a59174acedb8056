"""Paired tank on/off on a finished sweep (docs/PASSIVITY.md, issue 18).

A tank = 1 row whose tank never limited K (limited_share 0) ran bitwise the tank = 0
trajectory (the tank selects K_new every step; tests/test_energy.py), so its outcome is the
paper's. Every tank = 1 row that the tank did limit is run again with tank = 0 (the same
instance, seed and other params, at the sweep's batch width, so the floats are the sweep's),
plus unlimited rows as controls in the spare lanes (their metrics must come back equal).
Prints the pairs whose outcome changed, with the commands that replay each side.

With ``--select`` / ``--set`` the rows are the sweep's rows where FIELD = VALUE, run again
with the given overrides (e.g. the tank = 0 rows with a small tank: a paired study of a tank
that the sweep did not run), in the sweep's batch width, no controls.

  python scripts/tank_pairs.py runs/tank_cpu/results.csv [--out pairs.json] [--index I ...]
  python scripts/tank_pairs.py runs/tank_cpu/results.csv --select tank=0 --set tank=1 \
      --set tank_init=0 --set tank_min=0 --set tank_max=0.005 --out strict.json

The entry point of ``mjx_explorer.study.passivity`` (docs/PASSIVITY.md).
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag first)
from mjx_explorer.study import passivity

if __name__ == "__main__":
  sys.exit(passivity.tank_pairs_main(sys.argv[1:], prog="scripts/tank_pairs.py"))
