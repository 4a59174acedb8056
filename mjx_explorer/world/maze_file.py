"""What both maze file formats share (the planar ``maze`` and the 3-D ``maze3d``): the error,
the field readers that name the file and field of a bad value, and the centre line's header.
"""

from __future__ import annotations

import math

from mjx_explorer.world import limits


class MazeError(ValueError):
  """An invalid maze; the one-line message reads ``<file>: <field>: <what is wrong>``."""


def check(ok: bool, source: str, field: str, msg: str) -> None:
  if not ok:
    raise MazeError(f"{source}: {field}: {msg}")


def number(table: dict, key: str, source: str, field: str, default: float | None = None) -> float:
  check(key in table or default is not None, source, field, "missing")
  v = table.get(key, default)
  ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
  check(ok, source, field, f"must be a finite number, got {v!r}")
  return float(v)


def no_extra(table: dict, allowed: tuple[str, ...], source: str, prefix: str) -> None:
  extra = [k for k in table if k not in allowed]
  check(not extra, source, prefix + (extra[0] if extra else ""),
        f"unknown field (expected {', '.join(allowed)})")


def header(data: dict, source: str, dims: int) -> tuple[tuple[float, ...], float, float, list]:
  """The centre line's start and options, as the planar (``dims`` 2) and the 3-D format
  (3, ``maze3d.parse``) both write them: ``origin`` ([x, y] or [x, y, z], m), ``heading``
  (deg, within one turn), ``arc_step`` (deg in (0, 90], default 15) and the ``segments``
  array (a non-empty list, its items unparsed). Raises ``MazeError`` naming the field."""
  check("origin" in data, source, "origin", "missing")
  xy = data["origin"]
  what = "[x, y] in m" if dims == 2 else "[x, y, z] in m (a 3-D maze)"
  check(isinstance(xy, list) and len(xy) == dims, source, "origin", f"must be {what}, got {xy!r}")
  origin = tuple(number({"v": v}, "v", source, "origin") for v in xy)
  heading = number(data, "heading", source, "heading")
  check(abs(heading) <= limits.MAX_HEADING_TURNS, source, "heading",
        f"must be in [-{limits.MAX_HEADING_TURNS:g}, {limits.MAX_HEADING_TURNS:g}] deg (one "
        f"turn), got {heading:g}")
  arc_step = number(data, "arc_step", source, "arc_step", 15.0)
  check(0 < arc_step <= 90, source, "arc_step", f"must be in (0, 90], got {arc_step:g}")
  items = data.get("segments")
  check(items is not None, source, "segments", "missing")
  check(isinstance(items, list) and len(items) > 0, source, "segments",
        "must be a non-empty array")
  return origin, heading, arc_step, items
