"""A dependency-free progress line on stderr: fraction, rate and ETA."""

from __future__ import annotations

import sys
import time


class Progress:
  """``with Progress(total, unit) as p: p.update(done)`` prints ``[####  ] 40% 1.2k unit/s ETA 8 s``."""

  def __init__(self, total: float, unit: str = "env-steps", label: str = "",
               stream=None, min_interval: float = 0.5, enabled: bool = True):
    self.total, self.unit, self.label = float(total), unit, label
    self.stream = stream or sys.stderr
    self.min_interval, self.enabled = min_interval, enabled
    self.start = time.perf_counter()
    self._last = -1.0
    self.done = 0.0

  def __enter__(self) -> "Progress":
    return self

  def __exit__(self, *exc) -> None:
    if self.enabled and self._last >= 0:
      self.update(self.done, force=True)
      self.stream.write("\n")
      self.stream.flush()

  def update(self, done: float, force: bool = False, extra: str = "") -> None:
    self.done = float(done)
    now = time.perf_counter()
    if not self.enabled or (not force and now - self._last < self.min_interval):
      return
    self._last = now
    elapsed = max(now - self.start, 1e-9)
    frac = min(self.done / self.total, 1.0) if self.total else 1.0
    rate = self.done / elapsed
    eta = (self.total - self.done) / rate if rate > 0 else float("inf")
    bar = "#" * int(24 * frac)
    self.stream.write(
        f"\r{self.label}[{bar:<24}] {100 * frac:5.1f}% {_si(rate)} {self.unit}/s "
        f"elapsed {elapsed:5.0f} s ETA {eta:5.0f} s {extra}")
    self.stream.flush()


def _si(x: float) -> str:
  for unit, scale in (("M", 1e6), ("k", 1e3)):
    if abs(x) >= scale:
      return f"{x / scale:.2f}{unit}"
  return f"{x:.0f}"
