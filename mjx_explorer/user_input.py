"""User input: the one-line ``UserError``, TOML files, and the declarative config schema.

A config table is checked against a schema, a mapping of key -> ``Field`` (kind, default,
limits), by ``check_schema``; the Params sections of a config (``[params]``, ``[grid]``,
``[random]``, ``[tune]``) are checked against ``params.RULES`` and ``params.ORDER`` by the
``param_*`` helpers; the physical limits of the inputs (``world.limits``) hold the mazes'
starts and family sizes (``check_mazes``) and the maze generator's options
(``check_generator``). Every failure is one line ``<source>: <field>: <problem>``.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from pathlib import Path
from typing import Any, Collection, Mapping, Sequence

from mjx_explorer import params as params_lib
from mjx_explorer.planning import select
from mjx_explorer.world import catalog
from mjx_explorer.world import fields as fields_lib
from mjx_explorer.world import limits
from mjx_explorer.world import maze as maze_lib


class UserError(Exception):
  """A problem with the user's input: reported as one line, exit code 2."""


def _read_text(path: str | Path) -> str:
  try:
    return Path(path).read_text(encoding="utf-8")
  except OSError as err:
    raise UserError(f"{path}: cannot read ({err.strerror})") from None
  except UnicodeDecodeError as err:
    raise UserError(f"{path}: file: not UTF-8 text (byte 0x{err.object[err.start]:02x} at "
                    f"offset {err.start})") from None


def read_toml(path: str | Path) -> dict:
  """A TOML config file as a dict; unreadable or invalid files are ``UserError``s."""
  import tomllib
  text = _read_text(path)
  try:
    return tomllib.loads(text)
  except tomllib.TOMLDecodeError as err:
    raise UserError(f"{path}: syntax: invalid TOML: {err}".replace("\n", " ")) from None


Range = tuple[float, float]
REQUIRED = object()
"""``Field.default`` of a key that must be given."""


@dataclasses.dataclass(frozen=True)
class Field:
  """One key of a config table: its kind, default and limits.

  Attributes:
    kind: ``"int"``, ``"num"``, ``"str"``, ``"choice"``, ``"range"`` ([lo, hi], lo <= hi),
      ``"table"`` (nested ``keys``, or free keys checked by the caller) or ``"mazes"`` (a list
      of maze specs, no repeats).
    default: the value of an absent key (``REQUIRED``: absent is an error); not checked.
    lo: smallest integer (``"int"``). positive, nonneg: ``> 0`` / ``>= 0`` (``"num"``; for a
      ``"range"``, ``positive`` applies to lo).
    choices: the allowed values of a ``"choice"``.
    keys: the schema of a nested table (None: free keys).
    what: what a ``"str"`` must be, for the message ("a string", "a folder path").
    nonempty: a ``"str"`` or ``"mazes"`` must not be empty. any_gen: ``"mazes"`` accepts
      ``gen:*`` (one generated maze per instance).
    unit: shown in the docs (``describe``). absent: what an absent key means, for the docs
      where the default is None ("the file's stem").
    hi, hi_why: the largest value of a ``"num"`` (for a ``"range"``: the largest |lo| and
      |hi|), with its reason for the message (``world/limits.py``); None: no upper bound.
  """

  kind: str
  default: Any = None
  lo: int | None = None
  positive: bool = False
  nonneg: bool = False
  choices: tuple = ()
  keys: Mapping[str, "Field"] | None = None
  what: str = "a string"
  nonempty: bool = False
  any_gen: bool = False
  unit: str = ""
  absent: str = ""
  hi: float | None = None
  hi_why: str = ""


Schema = Mapping[str, Field]
GEN_ANY = "gen:*"


def error(source: str, field: str, msg: str) -> UserError:
  """The one-line user error ``<source>: <field>: <msg>`` (``<field>: <msg>`` where the
  field is its own source: a command-line flag, ``source=""``)."""
  return UserError(f"{source}: {field}: {msg}" if source else f"{field}: {msg}")


def is_num(v: Any) -> bool:
  """A finite int or float (not a bool)."""
  return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def one_of(v: Any, choices: Sequence, source: str, field: str, what: str) -> Any:
  """``v``, one of ``choices``; else ``<source>: <field>: unknown <what> 'v' (one of ...)``."""
  if v not in choices:
    raise error(source, field, f"unknown {what} {v!r} (one of {', '.join(choices)})")
  return v


def check_flags(args: Any, schema: Schema) -> None:
  """Command-line flags through the schema: each given (not None) ``args.<key>`` as
  ``value`` of its ``Field``; the message names the flag (``--solref-timeconst``)."""
  for key, f in schema.items():
    v = getattr(args, key)
    if v is not None:
      value(v, f, "", "--" + key.replace("_", "-"))


def check_schema(data: Any, schema: Schema, source: str, prefix: str = "") -> dict[str, Any]:
  """Every key of ``schema`` from ``data``: checked, or its default; unknown keys refused.

  Raises:
    UserError: ``<source>: <prefix><key>: <problem>``, the first problem in schema order.
  """
  if not isinstance(data, Mapping):
    raise error(source, prefix.rstrip(".") or "config", "must be a table")
  extra = [k for k in data if k not in schema]
  if extra:
    raise error(source, prefix + extra[0], f"unknown key (expected {', '.join(schema)})")
  out = {}
  for key, f in schema.items():
    field = prefix + key
    if key not in data:
      if f.default is REQUIRED:
        raise error(source, field, "missing")
      out[key] = check_schema({}, f.keys, source, field + ".") if f.keys is not None else f.default
    else:
      out[key] = value(data[key], f, source, field)
  return out


def value(v: Any, f: Field, source: str, field: str) -> Any:
  """One checked value of kind ``f.kind`` (floats as float, ranges as tuples)."""
  if f.kind == "int":
    if not isinstance(v, int) or isinstance(v, bool):
      raise error(source, field, f"must be an integer, got {v!r}")
    if f.lo is not None and v < f.lo:
      raise error(source, field, f"must be >= {f.lo}, got {v}")
    return v
  if f.kind == "num":
    if not is_num(v):
      raise error(source, field, f"must be a number, got {v!r}")
    if (f.positive and v <= 0) or (f.nonneg and v < 0):
      raise error(source, field, f"must be {'>' if f.positive else '>='} 0, got {v!r}")
    if f.hi is not None and v > f.hi:
      raise error(source, field, f"must be <= {f.hi:g} ({f.hi_why}), got {v!r}")
    return float(v)
  if f.kind == "str":
    if not isinstance(v, str) or (f.nonempty and not v):
      raise error(source, field, f"must be {f.what}")
    return v
  if f.kind == "choice":
    if v not in f.choices:
      raise error(source, field, f"must be one of {', '.join(f.choices)}, got {v!r}")
    return v
  if f.kind == "range":
    r = check_range(v, source, field, f.positive)
    if f.hi is not None and max(abs(r[0]), abs(r[1])) > f.hi:
      raise error(source, field, f"must lie within [-{f.hi:g}, {f.hi:g}] ({f.hi_why}), "
                                 f"got [{r[0]:g}, {r[1]:g}]")
    return r
  if f.kind == "table":
    if f.keys is not None:
      return check_schema(v, f.keys, source, field + ".")
    if not isinstance(v, dict):
      raise error(source, field, "must be a table")
    return v
  if f.kind == "mazes":
    if not isinstance(v, list) or (f.nonempty and not v):
      raise error(source, field, f"must be a {'non-empty ' if f.nonempty else ''}list of "
                  f"maze specs, got {v!r}")
    specs = tuple(maze_spec(s, source, f"{field}[{j}]", f.any_gen) for j, s in enumerate(v))
    if len(set(specs)) != len(specs):
      raise error(source, field, "repeated maze")
    return specs
  raise ValueError(f"{field}: unknown field kind {f.kind!r}")


def check_range(v: Any, source: str, field: str, positive: bool = False) -> Range:
  """``[lo, hi]`` of two finite numbers, lo <= hi (and lo > 0 if ``positive``)."""
  if not (isinstance(v, list) and len(v) == 2 and all(is_num(x) for x in v)):
    raise error(source, field, f"must be a range [lo, hi] of 2 numbers, got {v!r}")
  lo, hi = float(v[0]), float(v[1])
  if lo > hi:
    raise error(source, field, f"empty range: lo {lo:g} > hi {hi:g}")
  if positive and lo <= 0:
    raise error(source, field, f"must be > 0, got lo {lo:g}")
  return (lo, hi)


def maze_spec(spec: Any, source: str, field: str, any_gen: bool = True) -> str:
  """A maze spec: a shipped name or path (loaded and built here, cached), ``gen:<seed>`` or, where
  ``any_gen``, ``gen:*``."""
  if not isinstance(spec, str) or not spec:
    raise error(source, field, f"must be a maze name, path or gen:<seed>, got {spec!r}")
  if spec.startswith("gen:"):
    if not (spec == GEN_ANY and any_gen) and not spec[4:].isdigit():
      raise error(source, field, f"{spec!r}: expected {'gen:* or ' if any_gen else ''}gen:<seed>")
    return spec
  try:
    catalog.geometry(spec)
  except maze_lib.MazeError as err:
    raise error(source, field, str(err)) from None
  return spec


# ------------------------------------------------------------------ Params in a config


def param_name(name: str, source: str, field: str, allow_profile: bool = True) -> str:
  """A ``Params`` field name (or ``profile``); unknown names are refused with the list."""
  if not (name == "profile" and allow_profile) and name not in params_lib.FIELDS:
    raise error(source, field, f"unknown parameter (known: {', '.join(params_lib.FIELDS)})")
  return name


def profile_name(v: Any, source: str, field: str) -> str:
  if not isinstance(v, str) or v not in params_lib.PROFILES:  # a list is no dict key
    raise error(source, field, f"unknown profile {v!r} (choose from "
                f"{', '.join(params_lib.PROFILES)})")
  return v


F32_MAX = 3.4028234663852886e38
"""The largest float32: ``Params`` are float32 arrays, so a larger value would become inf."""


def param_number(v: Any, source: str, field: str) -> float:
  """A Params value: a finite number that float32 holds."""
  if not is_num(v):
    raise error(source, field, f"must be a number, got {v!r}")
  if abs(v) > F32_MAX:
    raise error(source, field, f"must be within float32's range (|x| <= {F32_MAX:.4g}: the "
                f"parameters are float32), got {v!r}")
  return float(v)


def param_values(table: Mapping, source: str, section: str = "params") -> dict[str, Any]:
  """``[params]``: field -> number (as float), ``profile`` -> a profile name."""
  out: dict[str, Any] = {}
  for k, v in table.items():
    name = f"{section}.{k}" if section else k  # "": a flat table (a params file)
    field = param_name(k, source, name) and name
    if k == "profile":
      out[k] = profile_name(v, source, field)
    else:
      out[k] = param_number(v, source, field)
  return out


def param_grid(table: Mapping, source: str, fixed: Mapping) -> tuple[tuple[str, tuple], ...]:
  """``[grid]``: field (or ``profile``) -> a non-empty list of distinct values."""
  grid = []
  for k, v in table.items():
    field = f"grid.{param_name(k, source, f'grid.{k}')}"
    if k in fixed:
      raise error(source, field, "also set in [params]")
    if not isinstance(v, list) or not v:
      raise error(source, field, f"must be a non-empty list of values, got {v!r}")
    if k == "profile":
      vals = tuple(profile_name(x, source, field) for x in v)
    elif not all(is_num(x) for x in v):
      raise error(source, field, f"must be a list of numbers, got {v!r}")
    else:
      vals = tuple(float(x) for x in v)
    if len(set(vals)) != len(vals):
      raise error(source, field, f"repeated value in {v!r}")
    grid.append((k, vals))
  return tuple(grid)


def param_ranges(table: Mapping, source: str, taken: Collection[str]
                 ) -> tuple[tuple[str, Range], ...]:
  """``[random]``: field -> [lo, hi], none of them in ``taken`` ([params], [grid])."""
  out = []
  for k, v in table.items():
    field = f"random.{param_name(k, source, f'random.{k}', allow_profile=False)}"
    if k in taken:
      raise error(source, field, "also set in [params] or [grid]")
    out.append((k, check_range(v, source, field)))
  return tuple(out)


def param_bounds(table: Mapping, source: str, section: str = "tune"
                 ) -> tuple[tuple[str, ...], tuple[float, ...], tuple[float, ...]]:
  """``[tune]``: tunable field -> bounds [lo, hi] (``params.check_bounds``); (names, lo, hi)."""
  if not table:
    raise error(source, section, "no parameters to tune: add e.g. k_min = [100.0, 1000.0]")
  names, lo, hi = [], [], []
  for k, v in table.items():
    field = f"{section}.{k}"
    if not isinstance(v, list):
      raise error(source, field, f"must be bounds [lo, hi], got {v!r}")
    a, b = check_range(v, source, field)
    problem = params_lib.check_bounds(k, a, b)
    if problem:
      raise error(source, field, problem)
    names.append(k), lo.append(a), hi.append(b)
  return tuple(names), tuple(lo), tuple(hi)


def feasible_box(base: Mapping[str, float], names: Sequence[str], lo: Sequence[float],
                 hi: Sequence[float], source: str, section: str = "tune") -> None:
  """Fails unless some point of the box (tuned bounds, the other fields at ``base``) meets
  ``params.ORDER``; the tuned values at ``base`` must also lie within their bounds."""
  low = {k: (v, v) for k, v in base.items()}
  low.update({k: (a, b) for k, a, b in zip(names, lo, hi)})
  least = {k: b[0] for k, b in low.items()}   # the smallest feasible value of each upper one
  most = {k: b[1] for k, b in low.items()}    # the largest feasible value of each lower one
  for a, c, gap in params_lib.ORDER:
    least[c] = max(least[c], least[a] + gap)
  for a, c, gap in reversed(params_lib.ORDER):
    most[a] = min(most[a], most[c] - gap)
  for a, c, gap in params_lib.ORDER:
    if any(least[k] > most[k] + 1e-9 for k in (a, c)):
      name = c if c in names else a
      field = f"{section}.{name}" if name in names else f"params.{name}"
      raise error(source, field, f"bounds infeasible: no {a} in [{low[a][0]:g}, {low[a][1]:g}] "
                  f"and {c} in [{low[c][0]:g}, {low[c][1]:g}] with {a} {'<' if gap else '<='} {c}")
  for k, a, b in zip(names, lo, hi):
    if not a <= base[k] <= b:
      raise error(source, f"{section}.{k}", f"initial value {base[k]:g} (from [params] or the "
                  f"paper) outside the bounds [{a:g}, {b:g}]")


# ------------------------------------------------------------------ world fields in a config


def check_world_value(key: str, v: float, source: str, field: str) -> None:
  """One value of a world field within its physical range (``fields.WorldField.problem``)."""
  problem = fields_lib.BY_NAME[key].problem(v)
  if problem:
    raise error(source, field, problem)


def world_grid_values(table: Mapping, world: Mapping, source: str
                      ) -> tuple[tuple[str, tuple], ...]:
  """The ``[grid]`` entries that are world fields (``fields.KEYS``), checked."""
  out = []
  for k, v in table.items():
    if k not in fields_lib.KEYS:
      continue
    field = f"grid.{k}"
    if world.get(k) is not None:
      raise error(source, field, f"also set in [world] ({k} = [lo, hi])")
    if not isinstance(v, list) or not v or not all(is_num(x) for x in v):
      raise error(source, field, f"must be a non-empty list of numbers, got {v!r}")
    vals = tuple(float(x) for x in v)
    if len(set(vals)) != len(vals):
      raise error(source, field, f"repeated value in {v!r}")
    for x in vals:
      check_world_value(k, x, source, field)
    out.append((k, vals))
  return tuple(out)


# ------------------------------------------------------------------ fields that are read


_PEG = "the floating peg (robot \"peg\") has no orientation control and no null space"
IGNORED: dict[tuple[str, str], dict[str, str]] = {
    **{("planner", p.name): select.unread(p.name) for p in select.TABLE},
    ("robot", "peg"): {"k_rot": _PEG, "zeta_rot": _PEG, "k_null": _PEG},
}
"""Params fields that a planner or robot does not read: a value other than the default is
refused (it would be recorded in the results as if it had been used). The planners' entries
are the planner table's (``planning.select.TABLE``, ``select.unread``)."""


def unread(name: str, values: Any, planner: str | None = None, robot: str | None = None,
           tuned: bool = False) -> str | None:
  """Why setting ``name`` to ``values`` (a number, or numbers of a grid or range) means
  nothing under ``planner`` and ``robot``, or None. ``tuned``: any value (tuning it)."""
  for key in (("planner", planner), ("robot", robot)):
    reasons = IGNORED[key] if key in IGNORED else {}
    if name not in reasons:
      continue
    reason = reasons[name]
    default = float(getattr(params_lib.Params(), name))
    vals = values if isinstance(values, (list, tuple)) else [values]
    if tuned or any(float(v) != default for v in vals):
      return f"{reason}; refused rather than recorded as used (default {default:g})"
  return None


def check_read(sections: Mapping[str, Mapping[str, Any]], source: str, planner: str | None,
               robot: str | None, tuned: Collection[str] = ()) -> None:
  """``unread`` over config sections (``{"params": {...}, "grid": {...}}``); the first
  problem is ``<source>: <section>.<field>: ...``."""
  for section, table in sections.items():
    for name, v in table.items():
      if name == "profile":
        continue
      problem = unread(name, v, planner, robot, tuned=section in tuned)
      if problem:
        raise error(source, f"{section}.{name}", problem)


# ------------------------------------------------------------------ physical limits of mazes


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
      lo, hi = check_range(v, source, f, positive=True)
      if isinstance(default[0], int) and not (float(lo).is_integer() and float(hi).is_integer()):
        raise error(source, f, f"must be a range of integers, got {v!r}")
      if k == "line_length" and hi < catalog.FIRST_LINE:
        raise error(source, f, f"the upper end must be >= {catalog.FIRST_LINE:g} m (a generated "
                    f"maze's first line, where the peg starts, is at least that long), got {hi:g}")
      out[k] = (int(lo), int(hi)) if isinstance(default[0], int) else (lo, hi)
      continue
    if k == "max_walls":
      out[k] = value(v, Field("int", lo=1), source, f)
      if out[k] > limits.MAX_WALLS:
        raise error(source, f, f"must be <= {limits.MAX_WALLS}, got {out[k]}")
      continue
    x = value(v, Field("num", positive=k not in ("min_x", "corner_prob"),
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


# ------------------------------------------------------------------ memory before work


def available_memory() -> int | None:
  """Bytes of memory available now (Linux /proc/meminfo), or None where unknown."""
  try:
    for line in Path("/proc/meminfo").read_text().splitlines():
      if line.startswith("MemAvailable:"):
        return int(line.split()[1]) * 1024
  except (OSError, ValueError, IndexError):
    pass
  return None


PLANNED_BYTES = 4096
"""Host memory one planned instance of a study takes before any compute (its Instance,
Params values, row text), bytes; an upper estimate."""


def check_memory(n: int, bytes_each: int, source: str, field: str, what: str) -> None:
  """Refuses ``n`` items of ``bytes_each`` that need more than half the available memory."""
  have = available_memory()
  need = n * bytes_each
  if have is not None and need > have / 2:
    raise error(source, field, f"{n} {what} need about {need / 2**30:.3g} GiB "
                f"({bytes_each} B each) before any compute, more than half the "
                f"{have / 2**30:.3g} GiB available; split the study")


# ------------------------------------------------------------------ documentation


def describe(schema: Schema, prefix: str = "") -> list[str]:
  """One line per key of ``schema``: ``key: kind (default ...; unit)``, nested tables
  flattened (``world.mazes``): what ``--help`` of ``sweep`` and ``tune`` lists."""
  lines = []
  for key, f in schema.items():
    name = prefix + key
    if f.kind == "table" and f.keys is not None:
      lines += describe(f.keys, name + ".")
      continue
    what = {"int": "integer" + (f" >= {f.lo}" if f.lo is not None else ""),
            "num": "number" + (" > 0" if f.positive else " >= 0" if f.nonneg else ""),
            "str": f.what, "choice": " | ".join(map(str, f.choices)),
            "range": "[lo, hi]", "mazes": "list of maze specs (name, path, gen:<seed>"
            + (", gen:*" if f.any_gen else "") + ")",
            "table": "table of Params fields" if f.what == "a string" else f.what
            }.get(f.kind, f.kind)
    default = ("required" if f.default is REQUIRED else
               f"default: {f.absent or 'none'}" if f.default in (None, {}) else
               f"default {_show(f.default)}")
    lines.append(f"{name}: {what} ({default}{'; ' + f.unit if f.unit else ''})")
  return lines


def _show(v: Any) -> str:
  if isinstance(v, tuple):
    return "[" + ", ".join(_show(x) for x in v) + "]"
  return f'"{v}"' if isinstance(v, str) else f"{v:g}" if isinstance(v, float) else str(v)
