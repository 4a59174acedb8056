"""The tables of docs/CALIBRATION.md from sweep results (issue 16): the main effects of a
randomised sensitivity sweep (``effects.py``) and experiments 2 and 3 from validation sweeps
(``validation.py``).

  python scripts/sensitivity.py [--results runs/sensitivity_cpu/results.csv] \
      [--config examples/sensitivity_cpu.toml] [--table docs/calibration/sensitivity.md]
  python scripts/validation_table.py nominal=runs/validate_nominal/results.csv \
      candidate3=runs/validate_candidate3/results.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

from mjx_explorer.user_input import UserError
from mjx_explorer.study import configs
from mjx_explorer.study import effects
from mjx_explorer.study import entry
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import validation


def read_table(path: str | Path) -> dict:
  """``results.read_table`` of a results.csv (a missing one is a user error naming it)."""
  path = Path(path)
  if not path.is_file():
    raise UserError(f"{path}: no such file (a sweep's results.csv)")
  return results_lib.read_table(path)


def sensitivity(config: str | Path, results: str | Path) -> str:
  """The main-effect table (``effects.markdown``) of the sweep ``config``'s factors over its
  ``results``: per factor, half of its range and profile, success, aborts, F_avg, dx_max."""
  rows = read_table(results)
  return effects.markdown(rows, effects.table(rows, effects.factors(configs.load_sweep(config))))


def cmd_sensitivity(args) -> int:
  text = sensitivity(args.config, args.results)
  Path(args.table).parent.mkdir(parents=True, exist_ok=True)
  Path(args.table).write_text(text, encoding="utf-8")
  print(text)
  return 0


def sensitivity_parser(prog: str = "sensitivity.py") -> entry.Parser:
  """The flags of ``scripts/sensitivity.py``."""
  ap = entry.parser(prog, "Main-effect table of a randomised sensitivity sweep (issue 16, "
                          "docs/CALIBRATION.md).")
  ap.add_argument("--config", default="examples/sensitivity_cpu.toml")
  ap.add_argument("--results", default="runs/sensitivity_cpu/results.csv")
  ap.add_argument("--table", default="docs/calibration/sensitivity.md")
  ap.set_defaults(func=cmd_sensitivity)
  return ap


def labelled(text: str) -> tuple[str, str]:
  """``LABEL=results.csv``: one scene's validation results."""
  label, eq, path = text.partition("=")
  if not eq or not label or not path:
    raise argparse.ArgumentTypeError(f"{text!r}: give LABEL=results.csv")
  return label, path


def validation_table(scenes: Sequence[tuple[str, str]]) -> str:
  """The validation table (``validation.rows_of``) of each (label, results.csv)."""
  lines = list(validation.HEADER)
  for label, path in scenes:
    lines += validation.rows_of(label, read_table(path))
  return "\n".join(lines)


def cmd_validation(args) -> int:
  print(validation_table(args.scenes))
  return 0


def validation_parser(prog: str = "validation_table.py") -> entry.Parser:
  """The arguments of ``scripts/validation_table.py``."""
  ap = entry.parser(prog, "Experiments 2 and 3 from validation sweeps (issue 16, "
                          "docs/CALIBRATION.md).")
  ap.add_argument("scenes", nargs="+", type=labelled, metavar="LABEL=results.csv")
  ap.set_defaults(func=cmd_validation)
  return ap


def sensitivity_main(argv: Sequence[str] | None = None, prog: str = "sensitivity.py") -> int:
  return entry.main(sensitivity_parser(prog), argv)


def validation_main(argv: Sequence[str] | None = None, prog: str = "validation_table.py") -> int:
  return entry.main(validation_parser(prog), argv)
