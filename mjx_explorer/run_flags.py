"""The flags of ``mjx-explorer run`` (``add``), kept apart from ``cli`` so the command module
stays one screen of dispatch; their checks are ``cli.RUN_FLAGS`` and ``fields.check_value`` (one
flag per world field of ``fields.TABLE``)."""

from __future__ import annotations

import argparse

from mjx_explorer import params as params_lib
from mjx_explorer.planning import select
from mjx_explorer.world import fields as fields_lib
from mjx_explorer.world import robot as robot_lib
from mjx_explorer.world import scene as scene_lib


def world_help(f: fields_lib.WorldField) -> str:
  """The help of a world field's flag: what it is, its unit, default and physical range."""
  unit = "" if f.unit == "-" else f", {f.unit}"
  default = "the maze's own" if f.nominal is None else f"{f.nominal:g}"
  return f"{f.help}{unit} (default {default}; range {f.range_text()})"


def add(p: argparse.ArgumentParser) -> None:
  """Adds the flags of ``run`` to its parser."""
  p.add_argument("--maze", default="maze1", help="shipped maze name, a .toml path, or gen:SEED")
  p.add_argument("--profile", default="self-tuning", help="high, low, self-tuning or all")
  p.add_argument("--robot", default="panda", choices=["panda", "peg"])
  p.add_argument("--peg", default="capsule", choices=list(robot_lib.PEG_SHAPES),
                 help="the peg's collision shape: capsule, or prism (the paper's flat-ended "
                      "cylinder as a convex mesh; docs/FIDELITY.md H12)")
  p.add_argument("--cone", default="pyramidal", choices=list(scene_lib.CONES),
                 help="MuJoCo's friction cone: pyramidal (MuJoCo's default) or elliptic "
                      "(isotropic; MJX and MuJoCo C agree under it: docs/FIDELITY.md H15)")
  p.add_argument("--planner", default="paper", choices=select.RUN_CHOICES,
                 help="; ".join(f"{e.name}: {e.help}" for e in select.TABLE if e.run)
                      + " (default paper)")
  p.add_argument("--duration", type=float, default=None,
                 help="time limit, s (default: 3 x the optimal completion time CT* = path "
                      "length / v_explore, rounded up to 5 s, at least 30 s: 80 s on maze1)")
  p.add_argument("--batch", type=int, default=1, help="randomised instances per profile")
  p.add_argument("--seed", type=int, default=0,
                 help="seed (>= 0) of the --batch starts and sensor noise (default 0)")
  p.add_argument("--noise", type=float, default=None, help="joint torque noise std, N m")
  for f in fields_lib.TABLE:
    p.add_argument(f.flag, dest=f.name, type=float, default=None, help=world_help(f))
  p.add_argument("--scene", help="scene preset TOML (scenes/nominal.toml, scenes/calibrated.toml): "
                                 "world and sensing values; the flags, --params and --set win")
  p.add_argument("--window", type=int, default=0,
                 help="wall window: K wall slots refilled with the walls nearest the peg "
                      "(default 0: a slot per wall; opt-in: K = 16 passes the CPU equivalence sweep, "
                      "K = 8 overflows; docs/BENCHMARKS.md, 'Wall window')")
  p.add_argument("--backend", default=None, choices=["mjx", "c"],
                 help="physics: mjx (the whole loop one XLA program) or c (MuJoCo C on the "
                      "CPU's threads under the same JAX controller and planner; no --window; "
                      "loop/backend_c.py); default: study.configs.default_backend (c on a CPU "
                      "under a cone the C backend's equivalence holds under, else mjx)")
  p.add_argument("--window-every", type=int, default=20,
                 help="refresh period of --window, control steps (default 20)")
  p.add_argument("--params", help="JSON/TOML file of parameters (e.g. tuned values)")
  p.add_argument("--set", action="append", metavar="NAME=VALUE",
                 help="override a parameter (repeatable); NAME is one of "
                      + ", ".join(params_lib.FIELDS) + " (units and meaning: docs, "
                      "mjx_explorer/params.py)")
  p.add_argument("--out", help="output folder (default runs/<maze>)")
  p.add_argument("--no-plot", action="store_true")
  p.add_argument("--quiet", action="store_true", help="no progress bar")
  p.add_argument("--replay", metavar="RESULTS.csv:INDEX",
                 help="rerun one instance of a sweep (its row and sweep.json) with a trace and "
                      "plot; only --out, --no-plot and --quiet apply")
