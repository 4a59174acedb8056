"""The file layer of the studies: every file a sweep, a tuning or a calibration writes,
the output folder checked before any compute (``out_folder``) and the Ctrl-C line that says
what is kept (``interrupted``).

Two ways to write, both through the one primitive ``_put`` (open, write, flush, fsync):
``write_atomic`` (a whole file: a sibling ``.tmp`` then ``os.replace``, so a reader sees the
old file or the new one, never half of one) and ``append`` (a chunk of rows added to a CSV;
a kill may leave its last line torn, which ``results.read_results`` drops on resume). A
storage fault (``ENOSPC``, ``EIO``, a read-only folder) is one ``UserError`` line naming
the file, not a traceback; what was on disk before stays, so the same command resumes
(issue 26 item 3; tests/test_faults.py replaces ``_put`` with a test double).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from mjx_explorer.user_input import UserError


def _put(path: Path, text: str, mode: str) -> None:
  """``text`` into ``path`` opened with ``mode`` ("w" or "a"), flushed and fsynced."""
  with open(path, mode, encoding="utf-8") as f:
    f.write(text)
    f.flush()
    os.fsync(f.fileno())


def _fault(path: Path, err: OSError) -> UserError:
  return UserError(f"{path}: cannot write ({err.strerror or err}); what was written before "
                   "is kept: fix the storage and run the same command to resume")


def write_atomic(path: str | Path, text: str) -> None:
  """The whole file ``path`` is ``text`` (or, after a fault, what it was before)."""
  path = Path(path)
  tmp = path.with_name(path.name + ".tmp")
  try:
    _put(tmp, text, "w")
    os.replace(tmp, path)
  except OSError as err:
    try:
      tmp.unlink(missing_ok=True)
    except OSError:
      pass
    raise _fault(path, err) from None


def append(path: str | Path, text: str) -> None:
  """``text`` added at the end of ``path`` (created if absent)."""
  path = Path(path)
  try:
    _put(path, text, "a")
  except OSError as err:
    raise _fault(path, err) from None


INTERRUPTED = 130
"""The exit code of a command stopped by Ctrl-C (``interrupted``)."""


def interrupted(kept: str) -> int:
  """After Ctrl-C: one line saying that ``kept`` holds the finished work and the same command
  resumes; returns the exit code, ``INTERRUPTED``. The command catches ``KeyboardInterrupt``
  around its own run and calls this."""
  print(f"\nmjx-explorer: interrupted; {kept}: run the same command to resume",
        file=sys.stderr)
  return INTERRUPTED


def out_folder(path: str | Path, label: str) -> Path:
  """An output folder checked before any compute: not a file, under a writable folder.

  Raises:
    UserError: ``<label>: <path> ...`` (label: ``--out`` or ``<config>: out``).
  """
  path = Path(path)
  if path.exists() and not path.is_dir():
    raise UserError(f"{label}: {path} is a file, not a folder")
  base = next(p for p in (path, *path.parents) if p.exists())
  if not base.is_dir():
    raise UserError(f"{label}: {path}: {base} is a file, not a folder")
  if not os.access(base, os.W_OK | os.X_OK):
    raise UserError(f"{label}: {path}: {base} is not writable")
  return path
