"""Mazes: TOML files, validation and wall geometry (NumPy only; random mazes: ``catalog``).

A maze is a planar channel of free width ``channel_width`` between two walls, given by its
centre line: an entry pose (``origin``, ``heading``) and a chain of straight lines, circular
arcs and sharp L corners, the paper's linear, curved and L-shaped parts (Sec. IV). Files use
m and deg; ``Geometry`` uses m and rad, in the robot base frame.

Arcs become chords whose vertices lie ON the true arc, so the centre polyline is slightly
shorter than ``Geometry.length``, which uses the true arc length R |turn| (the paper's ED,
1.06 m for maze 1). The side walls are the centre polyline offset by +-(w/2 + t/2) with miter
joins, extended back to an entry cap that closes the channel behind the entry; the exit is open.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from mjx_explorer.world import limits
from mjx_explorer.world import maze3d
from mjx_explorer.world.maze_file import MazeError, check, header, no_extra, number

MAZE_DIR = Path(__file__).resolve().parents[2] / "mazes"
KINDS = ("line", "arc", "corner")
_TOP = ("name", "description", "channel_width", "wall_thickness", "wall_height", "origin",
        "heading", "floor_z", "arc_step", "segments", "clutter")


@dataclasses.dataclass(frozen=True)
class Segment:
  """One part of the centre line.

  Attributes:
    kind: ``"line"``, ``"arc"`` or ``"corner"``.
    length: centre-line length, m (line: as given; arc: radius * |turn| in rad; corner: 0).
    radius: arc centre-line radius, m (0 otherwise).
    turn: heading change, deg, + = left (0 for a line).
  """

  kind: str
  length: float = 0.0
  radius: float = 0.0
  turn: float = 0.0


@dataclasses.dataclass(frozen=True)
class Clutter:
  """A screw lying in the channel: a capsule of ``radius`` (m) with ``length`` (m) between
  its sphere centres, at arc length ``at`` (m) along the centre polyline, ``offset`` (m,
  + = left) from it, turned ``angle`` (deg) from the channel direction.

  ``mass`` (kg) and ``friction`` (the screw's sliding friction coefficient mu on the maze's
  floor) are optional: None keeps the scene's screw (``scene.SCREW_MASS``, and the floor
  drag ``scene.SCREW_FRICTIONLOSS``, mu = 0.05 N / (10 g * g) = 0.51). Given, the screw's
  body mass and inertia are its own and its floor drag is the Coulomb force mu m g of each
  slide joint (``scene.screw_fields``); the bounds are ``limits.SCREW_MASS`` and
  ``limits.SCREW_FRICTION``. Kato et al. 2022 (Sec. IV-A) give no screw: these come from
  ordinary ISO metric screws (``scripts/dense_clutter.py``).
  """

  at: float
  offset: float = 0.0
  radius: float = 0.004
  length: float = 0.03
  angle: float = 0.0
  mass: float | None = None
  friction: float | None = None


@dataclasses.dataclass(frozen=True)
class Maze:
  """A maze as written in its TOML file (m, deg; robot base frame)."""

  name: str
  description: str
  channel_width: float
  wall_thickness: float
  wall_height: float
  origin: tuple[float, float]
  heading: float
  segments: tuple[Segment, ...]
  floor_z: float = 0.10
  arc_step: float = 15.0
  clutter: tuple[Clutter, ...] = ()
  source: str = "<generated>"


@dataclasses.dataclass(frozen=True, eq=False)
class Geometry:
  """Walls, centre line and exit of one maze; float64 arrays, m and rad, robot base frame.

  Attributes:
    centerline: (P, 2) centre polyline, entry to exit; arc chord vertices lie on the arc.
    centerline_s: (P,) polyline arc length at each vertex, m (the last is < ``length`` on arcs).
    piece_segment: (P-1,) index of the segment each polyline piece belongs to.
    length: optimal exploration distance: lines + radius * |turn| of arcs, m.
    walls: (W, 4) wall centre lines ``x0, y0, x1, y1``, each a slab of ``wall_thickness``:
      the left side, then the right side (entry to exit, sharing miter endpoints, collinear
      pieces merged), then the entry cap, which shares the first endpoints of both sides.
    wall_segment: (W,) segment index of each wall; -1 for the entry cap.
    entry, entry_dir, exit, exit_dir: (2,) points (m) and unit directions of travel.
    exit_halfwidth: channel_width / 2, m.
    clutter: (C, 6) rows ``x, y, radius, half_length, yaw (rad), 0``.
    clutter_body: (C, 2) rows ``mass (kg), floor friction mu`` of each screw; NaN where the
      maze gives none (the scene's screw).
  """

  centerline: np.ndarray
  centerline_s: np.ndarray
  piece_segment: np.ndarray
  length: float
  walls: np.ndarray
  wall_segment: np.ndarray
  wall_thickness: float
  wall_height: float
  floor_z: float
  channel_width: float
  entry: np.ndarray
  entry_dir: np.ndarray
  exit: np.ndarray
  exit_dir: np.ndarray
  exit_halfwidth: float
  clutter: np.ndarray
  clutter_body: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))


# ----------------------------------------------------------------------------------- parsing

def _segment(item: Any, i: int, source: str, w: float, t: float) -> Segment:
  f = f"segments[{i}]"
  check(isinstance(item, dict), source, f, "must be a table like { line = 0.2 }")
  kinds = [k for k in KINDS if k in item]
  other = [k for k in item if k != "turn"]
  check(bool(kinds), source, f, (f"unknown segment kind {other[0]!r}" if other else
                                 "no segment kind") + " (expected line, arc or corner)")
  check(len(kinds) == 1, source, f, f"one kind per segment, got {' and '.join(kinds)}")
  kind = kinds[0]
  no_extra(item, ("arc", "turn") if kind == "arc" else (kind,), source, f + ".")
  v = number(item, kind, source, f"{f}.{kind}")
  if kind == "line":
    check(v > 0, source, f"{f}.line", f"must be > 0, got {v:g}")
    return Segment("line", length=v)
  if kind == "corner":
    check(v != 0 and abs(v) <= 135, source, f"{f}.corner",
          f"must be in [-135, 135] and != 0, got {v:g}")
    return Segment("corner", turn=v)
  turn = number(item, "turn", source, f"{f}.turn")
  check(v > w / 2 + t, source, f"{f}.arc", f"radius must be > channel_width/2 + "
        f"wall_thickness = {w / 2 + t:g} (else the inner wall folds), got {v:g}")
  check(0 < abs(turn) <= 180, source, f"{f}.turn", f"|turn| must be in (0, 180], got {turn:g}")
  return Segment("arc", length=v * math.radians(abs(turn)), radius=v, turn=turn)


def _clutter(item: Any, i: int, source: str, w: float, length: float) -> Clutter:
  f = f"clutter[{i}]"
  check(isinstance(item, dict), source, f, "must be a table")
  names = tuple(x.name for x in dataclasses.fields(Clutter))
  no_extra(item, names, source, f + ".")
  defaults = Clutter(at=0.0)
  optional = ("mass", "friction")
  c = Clutter(**{k: number(item, k, source, f"{f}.{k}",
                           None if k == "at" else getattr(defaults, k))
                 for k in names if k not in optional},
              **{k: number(item, k, source, f"{f}.{k}") for k in optional if k in item})
  for k, problem in (("mass", limits.screw_mass_problem(c.mass)),
                     ("friction", limits.screw_friction_problem(c.friction))):
    check(problem is None, source, f"{f}.{k}", problem or "")
  check(0 <= c.at <= length, source, f"{f}.at",
        f"must be in [0, {length:.4f}] (the maze length), got {c.at:g}")
  check(c.radius > 0, source, f"{f}.radius", f"must be > 0, got {c.radius:g}")
  check(c.length >= 0, source, f"{f}.length", f"must be >= 0, got {c.length:g}")
  reach = abs(c.offset) + c.length / 2 * abs(math.sin(math.radians(c.angle))) + c.radius
  check(reach <= w / 2, source, f"{f}.offset", f"screw reaches {reach:.4f} m from the centre "
        f"line, beyond the channel half-width {w / 2:g} m")
  return c


def _versioned(data: dict, source: str) -> Any:
  """A table with a ``format`` key: 1 is this planar format (the key dropped, the same
  ``Maze`` as without it), 2 a 3-D maze (``maze3d.parse``)."""
  fmt = data["format"]
  check(isinstance(fmt, int) and not isinstance(fmt, bool) and fmt in (1, 2), source,
        "format", f"must be 1 (planar) or 2 (3-D: world/maze3d.py), got {fmt!r}")
  if fmt == 2:
    return maze3d.parse(data, source)
  return parse({k: v for k, v in data.items() if k != "format"}, source)


def parse(data: dict, source: str) -> Maze:
  """A validated ``Maze`` from a parsed TOML table; raises ``MazeError`` naming source, field.

  A ``format`` key picks the format (``_versioned``): absent or 1, this planar one; 2, a
  3-D maze (``maze3d.Maze3``)."""
  if "format" in data:
    return _versioned(data, source)
  no_extra(data, _TOP, source, "")
  check("name" in data, source, "name", "missing")
  for key in ("name", "description"):
    check(isinstance(data.get(key, ""), str), source, key, "must be a string")
  w, t, h = (number(data, k, source, k) for k in ("channel_width", "wall_thickness", "wall_height"))
  for k, v in (("channel_width", w), ("wall_thickness", t), ("wall_height", h)):
    check(v > 0, source, k, f"must be > 0, got {v:g}")
  # the limits before the segments, whose checks use them (an arc's radius vs a thick wall)
  check(limits.channel_problem(w) is None, source, "channel_width", limits.channel_problem(w))
  field, problem = limits.wall_problem(t, h) or ("", None)
  check(problem is None, source, field, problem or "")
  origin, heading, arc_step, items = header(data, source, 2)
  floor_z = number(data, "floor_z", source, "floor_z", 0.10)
  segs = tuple(_segment(item, i, source, w, t) for i, item in enumerate(items))
  for i, s in enumerate(segs):
    inner = 0 < i < len(segs) - 1 and "corner" not in (segs[i - 1].kind, segs[i + 1].kind)
    check(s.kind != "corner" or inner, source, f"segments[{i}]",
          "a corner must sit between two lines or arcs")
  items = data.get("clutter", [])
  check(isinstance(items, list), source, "clutter", "must be an array of tables ([[clutter]])")
  check(len(items) <= limits.MAX_CLUTTER, source, "clutter",
        f"{len(items)} screws, more than {limits.MAX_CLUTTER} (one scene slot each)")
  length = sum(s.length for s in segs)
  clutter = tuple(_clutter(item, i, source, w, length) for i, item in enumerate(items))
  maze = Maze(data["name"], data.get("description", ""), w, t, h, origin, heading, segs,
              floor_z, arc_step, clutter, source)
  validate(maze)
  return maze


def load(path: str | Path) -> Maze:
  """Reads and validates one maze file; TOML syntax errors become ``MazeError`` too."""
  try:
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
  except OSError as e:
    raise MazeError(f"{path}: file: cannot read ({e.strerror})") from None
  except tomllib.TOMLDecodeError as e:
    raise MazeError(f"{path}: syntax: invalid TOML: {e}".replace("\n", " ")) from None
  except UnicodeDecodeError as e:
    raise MazeError(f"{path}: file: not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset "
                    f"{e.start})") from None
  return parse(data, str(path))


def shipped_names() -> list[str]:
  """Names of the mazes in the repository's ``mazes/`` folder, sorted."""
  return sorted(p.stem for p in MAZE_DIR.glob("*.toml"))


def load_shipped(name: str) -> Maze:
  """A shipped maze by name (``"maze1"``), or a maze file by path."""
  if name in shipped_names():
    return load(MAZE_DIR / f"{name}.toml")
  check(Path(name).is_file(), name, "name", f"unknown maze (known: "
        f"{', '.join(shipped_names())}; or give the path of a .toml file)")
  return load(name)


def resolve(spec: str | Path) -> Maze:
  """A shipped maze name or a path to a maze file."""
  return load_shipped(str(spec))


def to_toml(maze: Maze) -> str:
  """The TOML text of ``maze``: ``parse(tomllib.loads(to_toml(m)), m.source) == m``."""
  def val(v: Any) -> str:
    if isinstance(v, tuple):
      return "[" + ", ".join(val(x) for x in v) + "]"
    return json.dumps(v, ensure_ascii=False) if isinstance(v, str) else repr(float(v))

  out = [f"{k} = {val(getattr(maze, k))}" for k in _TOP[:-2]] + ["segments = ["]
  for s in maze.segments:
    body = {"line": f"line = {val(s.length)}", "corner": f"corner = {val(s.turn)}",
            "arc": f"arc = {val(s.radius)}, turn = {val(s.turn)}"}[s.kind]
    out.append(f"  {{ {body} }},")
  out.append("]")
  for c in maze.clutter:
    out += ["", "[[clutter]]"] + [f"{k} = {val(v)}" for k, v in dataclasses.asdict(c).items()
                                  if v is not None]
  return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------------- geometry

def _unit(angle: Any) -> np.ndarray:
  """Unit vectors (..., 2) of angles (rad)."""
  return np.stack([np.cos(angle), np.sin(angle)], -1)


def _left(v: np.ndarray) -> np.ndarray:
  """Left normals (..., 2) of vectors (..., 2)."""
  return np.stack([-v[..., 1], v[..., 0]], -1)


def _centerline(maze: Maze) -> tuple[np.ndarray, np.ndarray, float]:
  """Vertices (P, 2), piece segment ids (P-1,) and exit heading (rad) of the centre line."""
  p, h = np.array(maze.origin, float), math.radians(maze.heading)
  pts, ids = [p], []
  for i, s in enumerate(maze.segments):
    turn = math.radians(s.turn)
    new = [p + s.length * _unit(h)] if s.kind == "line" else []
    if s.kind == "arc":
      sign, n = math.copysign(1.0, turn), math.ceil(abs(s.turn) / maze.arc_step - 1e-9)
      centre = p + sign * s.radius * _left(_unit(h))
      new = list(centre - sign * s.radius * _left(_unit(h + turn * np.arange(1, n + 1) / n)))
    h += turn
    pts, ids = pts + new, ids + [i] * len(new)
    p = pts[-1]
  return np.array(pts), np.array(ids, int), h


def _miter(pts: np.ndarray, d_in: np.ndarray, d_out: np.ndarray, off: float) -> np.ndarray:
  """Vertices (P, 2) offset by ``off`` (m, + = left) with miter joins, given the unit
  directions (P, 2) of the pieces arriving at and leaving each vertex."""
  na, nb = _left(d_in), _left(d_out)
  return pts + off * (na + nb) / (1.0 + np.sum(na * nb, -1, keepdims=True))


def build(maze: Maze) -> Geometry:
  """Centre line, walls, exit and clutter of a (valid) maze; see ``Geometry`` (a 3-D maze:
  ``maze3d.build``)."""
  if getattr(maze, "format", 1) == 2:
    return maze3d.build(maze)
  w, t = maze.channel_width, maze.wall_thickness
  pts, ids, h_exit = _centerline(maze)
  e_in, e_out = _unit(math.radians(maze.heading)), _unit(h_exit)
  # Walls and cap start w/2 + t/2 behind the entry: a peg of radius < w/2 centred at the
  # entry touches neither.
  ext = np.concatenate([[pts[0] - (w / 2 + t / 2) * e_in], pts])
  piece = np.diff(ext, axis=0)
  d = piece / np.linalg.norm(piece, axis=-1, keepdims=True)
  d_in, d_out = np.concatenate([[e_in], d]), np.concatenate([d, [e_out]])
  keep = np.ones(len(ext), bool)  # merge straight-through joints: fewer wall geoms
  keep[1:-1] = np.sum(d_in[1:-1] * d_out[1:-1], -1) < 1 - 1e-12
  sides = [_miter(ext, d_in, d_out, sign * (w / 2 + t / 2))[keep] for sign in (1.0, -1.0)]
  sides = [np.concatenate([v[:-1], v[1:]], -1) for v in sides]
  wall_seg = np.concatenate([[0], ids])[np.flatnonzero(keep)[1:] - 1]
  cap = np.concatenate([sides[1][0, :2], sides[0][0, :2]])
  geom = Geometry(
      centerline=pts, piece_segment=ids, length=float(sum(s.length for s in maze.segments)),
      centerline_s=np.concatenate([[0.0], np.cumsum(np.linalg.norm(piece[1:], axis=-1))]),
      walls=np.concatenate([sides[0], sides[1], [cap]]),
      wall_segment=np.concatenate([wall_seg, wall_seg, [-1]]), wall_thickness=t,
      wall_height=maze.wall_height, floor_z=maze.floor_z, channel_width=w, entry=pts[0].copy(),
      entry_dir=e_in, exit=pts[-1].copy(), exit_dir=e_out, exit_halfwidth=w / 2,
      clutter=np.zeros((0, 6)))
  rows = [_clutter_row(geom, c) for c in maze.clutter]
  body = [[math.nan if c.mass is None else c.mass,
           math.nan if c.friction is None else c.friction] for c in maze.clutter]
  return dataclasses.replace(geom, clutter=np.array(rows, float).reshape(-1, 6),
                             clutter_body=np.array(body, float).reshape(-1, 2))


def _clutter_row(geom: Geometry, c: Clutter) -> list[float]:
  """``x, y, radius, half_length, yaw, 0`` of one screw (m, rad)."""
  s = geom.centerline_s
  k = int(np.clip(np.searchsorted(s, c.at, side="right") - 1, 0, len(s) - 2))
  a, b = geom.centerline[k], geom.centerline[k + 1]
  d = (b - a) / np.linalg.norm(b - a)
  p = a + min(c.at - s[k], s[k + 1] - s[k]) * d + c.offset * _left(d)
  return [p[0], p[1], c.radius, c.length / 2, math.atan2(d[1], d[0]) + math.radians(c.angle), 0.0]


def _point_seg(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
  """Distance (...) from points p to segments [a, b], all broadcast (..., 2), m."""
  ab = b - a
  u = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0.0, 1.0)
  return np.linalg.norm(p - a - u[..., None] * ab, axis=-1)


def _seg_seg(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
  """Distance (...) between segments [a0, a1] and [b0, b1], broadcast (..., 2), m."""
  def side(o, p, q):  # orientation of q about the line o -> p
    return np.sign((p - o)[..., 0] * (q - o)[..., 1] - (p - o)[..., 1] * (q - o)[..., 0])
  crossing = ((side(a0, a1, b0) * side(a0, a1, b1) < 0) & (side(b0, b1, a0) * side(b0, b1, a1) < 0))
  d = np.minimum(np.minimum(_point_seg(a0, b0, b1), _point_seg(a1, b0, b1)),
                 np.minimum(_point_seg(b0, a0, a1), _point_seg(b1, a0, a1)))
  return np.where(crossing, 0.0, d)


def _self_intersection(maze: Maze, geom: Geometry) -> tuple[int, int] | None:
  """Segment pair (i, j) where the channel comes too close to itself, or None.

  (a) Every centre piece keeps w/2 + t/2 from every side wall: exact for a good channel; it
  catches walls folding into the channel (e.g. a U bottom shorter than w + t). (b) Pieces
  more than pi/2 c apart along the path are at least c = w + 2t apart: a turn of at most
  180 deg at radius >= c/2 never brings them closer (sin x >= 2x/pi), so only a path that
  comes back onto itself is caught; closer pairs are left to (a).
  """
  w, t = maze.channel_width, maze.wall_thickness
  c, pts, ids, s = w + 2 * t, geom.centerline, geom.piece_segment, geom.centerline_s
  a0, a1 = pts[:-1, None], pts[1:, None]
  walls, wall_seg = geom.walls[geom.wall_segment >= 0], geom.wall_segment[geom.wall_segment >= 0]
  bad = _seg_seg(a0, a1, walls[None, :, :2], walls[None, :, 2:]) < (w / 2 + t / 2) * (1 - 1e-9)
  pairs = [(ids[i], wall_seg[k]) for i, k in zip(*np.nonzero(bad))]
  close = _seg_seg(a0, a1, pts[None, :-1], pts[None, 1:]) < c * (1 - 1e-9)
  far = (s[None, :-1] - s[1:, None] >= math.pi / 2 * c) & (ids[:, None] != ids[None, :])
  pairs += [(ids[i], ids[j]) for i, j in zip(*np.nonzero(close & far))]
  return tuple(sorted(map(int, min(pairs, key=lambda p: (max(p), min(p)))))) if pairs else None


def validate(maze: Maze) -> Geometry:
  """The geometry of ``maze`` after the whole-path checks; raises ``MazeError``.

  No joint of the polyline may turn by more than 150 deg (a corner next to a coarse arc), the
  channel must not cross or crowd itself (``_self_intersection``), and every wall endpoint must
  keep ``limits.REACH[0] <= r <= limits.REACH[1]`` m from the Panda's base axis. A 3-D maze:
  ``maze3d.validate``.
  """
  if getattr(maze, "format", 1) == 2:
    return maze3d.validate(maze)
  problem = limits.channel_problem(maze.channel_width)
  check(problem is None, maze.source, "channel_width", problem or "")
  field, problem = limits.wall_problem(maze.wall_thickness, maze.wall_height) or ("", None)
  check(problem is None, maze.source, field, problem or "")
  n = limits.pieces([s.turn for s in maze.segments if s.kind == "arc"], maze.arc_step,
                    sum(s.kind == "line" for s in maze.segments))
  check(n <= limits.MAX_PIECES, maze.source, "arc_step", f"{maze.arc_step:g} deg makes {n} "
        f"centre-line pieces, more than {limits.MAX_PIECES} ({limits.MAX_WALLS} walls): "
        "raise arc_step")
  geom = build(maze)
  d = np.diff(geom.centerline, axis=0)
  cos = np.sum(d[:-1] * d[1:], -1) / np.prod(np.linalg.norm([d[:-1], d[1:]], axis=-1), 0)
  sharp = np.flatnonzero(cos < math.cos(math.radians(150.0)))
  check(not len(sharp), maze.source, f"segments[{geom.piece_segment[sharp[0] + 1]}]" if
        len(sharp) else "", "the path turns by more than 150 deg at one point (lower arc_step)")
  pair = _self_intersection(maze, geom)
  check(pair is None, maze.source, "segments",
        f"path intersects itself (segment {pair[0]} and segment {pair[1]})" if pair else "")
  ends = geom.walls.reshape(-1, 2, 2)
  r = np.linalg.norm(ends, axis=-1)
  out = np.argwhere((r < limits.REACH[0]) | (r > limits.REACH[1]))
  k, e = out[0] if len(out) else (0, 0)
  field = f"segments[{geom.wall_segment[k]}]" if geom.wall_segment[k] >= 0 else "origin"
  x, y = ends[k, e]
  check(not len(out), maze.source, field, f"point ({x:.2f}, {y:.2f}) outside the Panda's "
        f"reach ({limits.REACH[0]:.2f} m <= r <= {limits.REACH[1]:.2f} m from the base axis)")
  return geom


def is_past_exit(geom: Geometry, xy: Any) -> np.ndarray:
  """Whether points xy (..., 2) (m) are beyond the exit line, within 2 channel widths of the
  exit point laterally: dot(xy - exit, exit_dir) > 0 and |cross| <= 2 w. Shape (...,).

  The host-side (NumPy, float64) twin of the rollout's success test ``metrics.past_exit``
  under the exact logic, for checks before any compute (``census.degenerate``); a test keeps
  the two equal."""
  rel = np.asarray(xy, float) - geom.exit
  return (rel @ geom.exit_dir > 0) & (np.abs(rel @ _left(geom.exit_dir)) <= 4 * geom.exit_halfwidth)


def progress(geom: Geometry, xy: Any) -> np.ndarray:
  """Polyline arc length (...,) of the centre-line point closest to points xy (..., 2), m."""
  p = np.asarray(xy, float)[..., None, :]
  a, ab = geom.centerline[:-1], np.diff(geom.centerline, axis=0)
  u = np.clip(np.sum((p - a) * ab, -1) / np.sum(ab * ab, -1), 0.0, 1.0)
  k = np.argmin(np.linalg.norm(p - a - u[..., None] * ab, axis=-1), -1)
  u_k = np.take_along_axis(u, k[..., None], -1)[..., 0]
  return geom.centerline_s[k] + u_k * np.diff(geom.centerline_s)[k]
