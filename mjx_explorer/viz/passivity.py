"""The energy-tank figure of docs/PASSIVITY.md (issue 18): tank energy, contact-port power
and cumulative injection over a run of ``study.passivity.tank_lanes``.

  python scripts/passivity_figure.py [--duration 60] [--out docs/figures/passivity_maze1.png]

Writes the figure and, beside it, a JSON of the lanes' metrics.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from mjx_explorer.user_input import UserError
from mjx_explorer.study import entry
from mjx_explorer.study import passivity
from mjx_explorer.study import summary
from mjx_explorer.viz import paper as paper_plots
from mjx_explorer.viz import pyplot as pyplot_lib


def tank_figure(tr: dict, dt: float, maze: str, lanes=passivity.LANES):
  """Three panels over t: tank energy (mJ), port power F_ext . v (mW) and cumulative
  injection (mJ) of each lane while it runs; the injection the unit asks for (lane 0)."""
  plt = pyplot_lib.pyplot()
  fig, ax = plt.subplots(3, 1, figsize=(7.5, 7.0), sharex=True)
  for j, (label, _) in enumerate(lanes):
    live = ~tr["done"][:, j]
    t = tr["t"][:, j][live]
    ax[0].plot(t, 1e3 * tr["tank"][:, j][live], label=label, lw=1.2)
    power = np.diff(np.concatenate([[0.0], tr["port"][:, j]]))[live] / (passivity.EVERY * dt)
    ax[1].plot(t, 1e3 * power, lw=0.7, label=label)
    ax[2].plot(t, 1e3 * tr["injected"][:, j][live], lw=1.2, label=f"injected, {label}")
  ax[2].plot(tr["t"][:, 0], 1e3 * tr["wanted"][:, 0], "k:", lw=1.0,
             label="injection the unit asks for (tank 0)")
  ax[0].set_ylabel("tank energy (mJ)")
  ax[0].set_title(f"{maze}, floating peg, self-tuning: the energy tank (issue 18)")
  ax[1].set_ylabel("port power F_ext . v (mW)")
  ax[2].set_ylabel("cumulative injection (mJ)")
  ax[2].set_xlabel("t (s)")
  for a in ax:
    a.legend(fontsize=7, loc="best")
    a.grid(alpha=0.3)
  return fig


def cmd_figure(args) -> int:
  if not args.duration > 0:
    raise UserError(f"--duration: {args.duration:g} s; give a positive time")
  cfg, tr, rows = passivity.tank_lanes(args.maze, args.duration)
  out = Path(args.out)
  paper_plots.save(tank_figure(tr, cfg.dt, args.maze), out)
  text = json.dumps(summary.jsonable(rows), indent=1)
  out.with_suffix(".json").write_text(text + "\n")
  print(text)
  return 0


def build_parser(prog: str = "passivity_figure.py") -> entry.Parser:
  ap = entry.parser(prog, __doc__)
  ap.add_argument("--duration", type=float, default=60.0)
  ap.add_argument("--maze", default="maze1")
  ap.add_argument("--out", default="docs/figures/passivity_maze1.png")
  ap.set_defaults(func=cmd_figure)
  return ap


def main(argv: Sequence[str] | None = None, prog: str = "passivity_figure.py") -> int:
  return entry.main(build_parser(prog), argv)
