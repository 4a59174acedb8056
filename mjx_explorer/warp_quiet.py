"""Silences MuJoCo's "Failed to import warp" lines where warp is not installed.

``mujoco.mjx.warp`` (imported by every ``import mujoco.mjx``) tries ``import warp`` and
``mujoco_warp`` and ``print``s ``Failed to import warp: ...`` and ``Failed to import
mujoco_warp: ...`` to stdout when they are absent: two lines on every command, and in every
table a user pipes. MJX on CPU and on CUDA through XLA does not need warp. ``install`` adds an
import hook that runs that one module with stdout filtered: exactly those lines are dropped,
anything else the module prints goes through, and nothing changes where warp is installed
(its own errors then stay visible).
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import io
import sys

MODULE = "mujoco.mjx.warp"
PREFIXES = ("Failed to import warp:", "Failed to import mujoco_warp:")


def drop_warp_lines(text: str) -> str:
  """``text`` without the lines that start with one of ``PREFIXES``."""
  return "".join(l for l in text.splitlines(keepends=True) if not l.startswith(PREFIXES))


class _Loader(importlib.abc.Loader):
  def __init__(self, inner: importlib.abc.Loader):
    self.inner = inner

  def create_module(self, spec):
    return self.inner.create_module(spec)

  def exec_module(self, module) -> None:
    real, buf = sys.stdout, io.StringIO()
    sys.stdout = buf
    try:
      self.inner.exec_module(module)
    finally:
      sys.stdout = real
      real.write(drop_warp_lines(buf.getvalue()))


class _Finder(importlib.abc.MetaPathFinder):
  def find_spec(self, name, path, target=None):
    if name != MODULE:
      return None
    sys.meta_path.remove(self)  # once: find the real spec, then wrap its loader
    spec = importlib.util.find_spec(name)
    if spec is not None and spec.loader is not None:
      spec.loader = _Loader(spec.loader)
    return spec


def install() -> bool:
  """Installs the hook when warp is absent and mujoco.mjx not yet imported; whether it did."""
  if MODULE in sys.modules or importlib.util.find_spec("warp") is not None:
    return False
  if not any(isinstance(f, _Finder) for f in sys.meta_path):
    sys.meta_path.insert(0, _Finder())
  return True
