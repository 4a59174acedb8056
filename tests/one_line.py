"""The project's bad-input rule as one check: a command's ``main(argv)`` exits with status 2
and writes exactly one line to stderr, naming the flag, file or field at fault."""

from __future__ import annotations

from typing import Callable, Sequence


def exit_code(main: Callable[[Sequence[str]], int], argv: Sequence[str]) -> int:
  """``main(argv)``'s status, whether it returns it or raises SystemExit (argparse)."""
  try:
    return main(list(argv))
  except SystemExit as err:
    return err.code


def assert_one_line(main: Callable[[Sequence[str]], int], argv: Sequence[str], needle: str,
                    capsys) -> None:
  """Exit 2 and one line of stderr holding ``needle``."""
  code = exit_code(main, argv)
  assert code == 2
  lines = capsys.readouterr().err.strip().splitlines()
  assert len(lines) == 1 and needle in lines[0], lines
