"""The command lines of the study drivers whose entry points are ``scripts/*.py``.

Each driver module (``study/census_run.py``, ``study/passivity.py``, ...) declares its flags
on a ``Parser`` and runs through ``main``: a bad flag or a user error is one line
``<prog>: error: <flag, file or field>: <problem>`` on stderr, exit code 2, nothing written
(the contract of ``mjx-explorer``, ``cli.py``). ``scripts/`` holds only the entry points.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from mjx_explorer import params as params_lib
from mjx_explorer.user_input import UserError
from mjx_explorer.world import maze as maze_lib

ERRORS = (UserError, maze_lib.MazeError, params_lib.ParamsError)
"""The user errors a driver reports as one line (exit 2) instead of a traceback."""


class Parser(argparse.ArgumentParser):
  """argparse with one-line errors: ``<prog>: error: <problem> (see <prog> --help)``, exit 2."""

  def error(self, message: str):
    self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parser(prog: str, doc: str | None) -> Parser:
  """The parser of one driver: ``prog`` (the script's path), the first paragraph of ``doc``."""
  return Parser(prog=prog, description=(doc or "").split("\n\n")[0],
                formatter_class=argparse.RawDescriptionHelpFormatter)


def subparsers(ap: Parser):
  """Required sub-commands, each a ``Parser`` (one-line errors there too)."""
  return ap.add_subparsers(dest="cmd", required=True, parser_class=Parser)


def main(ap: Parser, argv: Sequence[str] | None = None) -> int:
  """Parses ``argv`` and runs ``args.func(args)``; a user error is one line, exit 2."""
  args = ap.parse_args(argv)
  try:
    return int(args.func(args) or 0)
  except ERRORS as err:
    print(f"{ap.prog}: error: {err}", file=sys.stderr)
    return 2
