"""The physical limits of a study's inputs (``world.limits``) applied to its config tables:
starts inside every maze's channel, and the options of the maze generator typed by
``catalog.generate``'s defaults and held to the limits. Failures are one line
``<source>: <field>: <problem>`` (``user_input.UserError``).
"""

from __future__ import annotations

import inspect
from typing import Any, Mapping

from mjx_explorer import user_input
from mjx_explorer.user_input import Field, Range, error
from mjx_explorer.world import catalog
from mjx_explorer.world import limits

GENERATOR_KEYS = tuple(k for k in inspect.signature(catalog.generate).parameters
                       if k not in ("seed", "max_tries"))
"""Options of ``catalog.generate`` a tuning set's ``generator`` table may give."""


def _generator_width(generator: Mapping) -> float:
  default = inspect.signature(catalog.generate).parameters["channel_width"].default
  return float(generator.get("channel_width", default))


def check_mazes(specs, source: str, lateral: Range | None = None, field: str = "",
                generator: Mapping = {}, widths=(), family: Mapping[str, list] | None = None,
                family_fields: Mapping[str, str] | None = None) -> None:
  """Every maze of ``specs`` within the physical limits, one maze at a time.

  Starts (``lateral`` given): every start offset in ``lateral`` (m) keeps the peg in the
  maze's channel (``limits.start_problem``); generated mazes have the generator's channel
  width, and ``widths`` (a maze family's channel widths, m) replace every maze's own.
  Family (``family`` given: ``{"channel_width": [...], "arc_scale": [...]}``): every shipped
  or file maze is a valid maze at every listed width and arc scale; ``family_fields`` names
  the config field of each key.
  """
  family = family or {}
  widths_f = family.get("channel_width") or [None]
  scales = family.get("arc_scale") or [None]
  for spec in specs:
    if lateral is not None:
      width = (min(widths) if widths else _generator_width(generator)
               if spec.startswith("gen:") else catalog.geometry(spec).channel_width)
      problem = limits.start_problem(width, lateral)
      if problem:
        raise error(source, field, f"{spec}: {problem}")
    if spec.startswith("gen:") or (widths_f == [None] and scales == [None]):
      continue
    for w in widths_f:
      for sc in scales:
        try:
          catalog.geometry(spec, (), w, sc)
        except ValueError as err:
          key = "channel_width" if sc is None else "arc_scale"
          raise error(source, family_fields[key], f"{spec} at channel_width {w}, arc_scale "
                      f"{sc}: {str(err).split(': ', 2)[-1]}") from None


def check_generator(table: Mapping, source: str, field: str) -> dict[str, Any]:
  """The ``generator`` options of ``catalog.generate``, typed by its defaults and held to the
  physical limits (a channel the peg fits, positive sizes, bounded walls)."""
  sig = inspect.signature(catalog.generate).parameters
  out = {}
  for k, v in table.items():
    f = f"{field}.{k}"
    if k not in GENERATOR_KEYS:
      raise error(source, f, f"unknown option (expected {', '.join(GENERATOR_KEYS)})")
    default = sig[k].default
    if isinstance(default, tuple):
      lo, hi = user_input.check_range(v, source, f, positive=True)
      if isinstance(default[0], int) and not (float(lo).is_integer() and float(hi).is_integer()):
        raise error(source, f, f"must be a range of integers, got {v!r}")
      if k == "line_length" and hi < catalog.FIRST_LINE:
        raise error(source, f, f"the upper end must be >= {catalog.FIRST_LINE:g} m (a generated "
                    f"maze's first line, where the peg starts, is at least that long), got {hi:g}")
      out[k] = (int(lo), int(hi)) if isinstance(default[0], int) else (lo, hi)
      continue
    if k == "max_walls":
      out[k] = user_input.value(v, Field("int", lo=1), source, f)
      if out[k] > limits.MAX_WALLS:
        raise error(source, f, f"must be <= {limits.MAX_WALLS}, got {out[k]}")
      continue
    x = user_input.value(v, Field("num", positive=k not in ("min_x", "corner_prob"),
                                  nonneg=k == "corner_prob"), source, f)
    walls = limits.wall_problem(x if k == "wall_thickness" else limits.MIN_WALL_THICKNESS,
                                x if k == "wall_height" else limits.MIN_WALL_HEIGHT)
    problem = (limits.channel_problem(x) if k == "channel_width" else
               walls[1] if walls else
               f"must be in [0, 1], got {x:g}" if k == "corner_prob" and x > 1 else
               f"must be in (0, 135] deg, got {x:g}" if k == "corner_turn" and x > 135 else None)
    if problem:
      raise error(source, f, problem)
    out[k] = x
  return out
