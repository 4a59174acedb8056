"""Tank energy and contact-port power over a maze-1 run (docs/PASSIVITY.md, issue 18).

The floating peg, self-tuning profile, paper planner, one start, three lanes in one batch:
the paper's unit (tank 0: the tank only observed; the default tank and a fixed 40 mJ budget
never limit on this run, docs/PASSIVITY.md), a 5 mJ tank that starts empty and is refilled
by half the dissipation, and an empty tank (tank_max 0: K may only change in ways that
inject nothing). Writes the figure and a JSON of the lanes' metrics.

  python scripts/passivity_figure.py [--duration 60] [--out docs/figures/passivity_maze1.png]

The entry point of ``mjx_explorer.viz.passivity`` (the lanes: ``study.passivity.tank_lanes``).
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag first)
from mjx_explorer.viz import passivity

if __name__ == "__main__":
  sys.exit(passivity.main(sys.argv[1:], prog="scripts/passivity_figure.py"))
