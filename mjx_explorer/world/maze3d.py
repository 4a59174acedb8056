"""3-D mazes (maze file ``format = 2``): channels that climb and descend (NumPy only).

Kato et al. 2022 close with "we will consider the extension of our proposed methodology to
3D mazes". A 3-D maze is a closed channel of free width ``channel_width`` (horizontal, across
the path) and free height ``channel_height`` (across the path, in the vertical plane of the
path), bounded by four wall slabs per centre-line piece: left, right, floor and ceiling. Its
centre line starts at ``origin = [x, y, z]`` (the channel's axis, where the peg's centre
starts) with ``heading`` (deg) and is a chain of

  * ``{ line = L }`` a level line of horizontal run L (m), or ``{ line = L, rise = dz }`` a
    ramp climbing dz (m) over that run (slope atan(|dz| / L) <= ``limits.MAX_SLOPE``);
  * ``{ arc = R, turn = deg }`` a level arc, or ``{ arc = R, turn = deg, rise = dz }`` a helix
    (the arc's plan, climbing dz uniformly over it);
  * ``{ shaft = dz }`` a vertical shaft (dz != 0, up or down) between two lines: the channel
    turns by 90 deg in its vertical plane at both ends, its cross-section there is
    channel_width x channel_height, both horizontal;
  * ``{ corner = deg }`` a sharp L corner in plan, between two level pieces.

A file without ``format`` (or ``format = 1``) is a planar maze and is parsed by
``maze.parse`` as before, to the same ``Maze`` and ``Geometry``; ``maze.parse`` hands a
``format = 2`` table to ``parse`` here. Units as in 2-D files: m and deg; ``Geometry3`` uses
m and rad, robot base frame.

Walls (``Geometry3.slabs``): every slab is a box (centre, orientation, half sizes), so that
the scene's existing wall slots (``SceneConfig.wall_geom = "box"``) hold them unchanged; box
fields for the slots come from ``slot_fields``. Piece k has the frame d_k (unit tangent),
n_k (horizontal left normal: left of the plan direction, of the heading for a shaft) and
u_k = d_k x n_k (up for a level piece, backwards for a shaft going up). The side slabs are
the centre line offset by +-(w/2 + t/2) n with miter joins in plan, the floor and ceiling
slabs the centre line offset by -+(H/2 + t/2) u with miter joins in the vertical plane (the
2-D ``maze._miter`` on the other normal); every slab is lengthened beyond its joints by t/2
and by what the other normal's turn opens (side slabs: (H/2 + t) tan(|turn in u| / 2),
floor and ceiling: (w/2 + t) tan(|turn in n| / 2)), so the joints leave no gap a peg could
pass. An entry cap closes the channel w/2 + t/2 behind the entry; the exit is open.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np

from mjx_explorer.world import limits
from mjx_explorer.world.maze_file import MazeError, check, header, no_extra, number

FORMAT = 2
"""The maze file format of 3-D mazes (``format = 2``); planar files have none (or 1)."""
KINDS = ("line", "arc", "corner", "shaft")
_TOP = ("format", "name", "description", "channel_width", "channel_height", "wall_thickness",
        "origin", "heading", "arc_step", "segments")
SLAB_KINDS = ("left", "right", "floor", "ceiling", "cap")
"""``Geometry3.slab_kind`` values index this tuple."""


@dataclasses.dataclass(frozen=True)
class Segment3:
  """One part of a 3-D centre line.

  Attributes:
    kind: ``"line"``, ``"arc"``, ``"corner"`` or ``"shaft"``.
    run: horizontal length, m (line: as given; arc: radius * |turn| in rad; else 0).
    radius: arc centre-line radius, m (0 otherwise).
    turn: heading change in plan, deg, + = left (arcs and corners).
    rise: height gained over the segment, m (+ = up; a shaft's ``shaft`` value).
  """

  kind: str
  run: float = 0.0
  radius: float = 0.0
  turn: float = 0.0
  rise: float = 0.0

  @property
  def length(self) -> float:
    """Centre-line length, m: sqrt(run^2 + rise^2) (a helix: its true length)."""
    return math.hypot(self.run, self.rise)

  @property
  def slope(self) -> float:
    """|rise| / run as an angle, deg (90 for a shaft, 0 for a corner)."""
    if self.kind == "corner":
      return 0.0
    return 90.0 if self.run == 0.0 else math.degrees(math.atan2(abs(self.rise), self.run))


@dataclasses.dataclass(frozen=True)
class Maze3:
  """A 3-D maze as written in its TOML file (m, deg; robot base frame)."""

  name: str
  description: str
  channel_width: float
  channel_height: float
  wall_thickness: float
  origin: tuple[float, float, float]
  heading: float
  segments: tuple[Segment3, ...]
  arc_step: float = 15.0
  source: str = "<generated>"
  format: int = FORMAT


@dataclasses.dataclass(frozen=True, eq=False)
class Geometry3:
  """Slabs, centre line and exit of one 3-D maze; float64 arrays, m and rad, base frame.

  Attributes:
    centerline: (P, 3) centre polyline, entry to exit (helix chord vertices on the helix).
    centerline_s: (P,) polyline length at each vertex, m.
    piece_segment: (P-1,) segment index of each polyline piece.
    length: optimal exploration distance, m: the sum of the segments' true lengths
      (``Segment3.length``; a helix is measured on the helix, not on its chords).
    climb: highest less lowest centre-line z, m.
    slabs: (W, 10) boxes ``cx, cy, cz, qw, qx, qy, qz, hx, hy, hz``: centre (m), orientation
      (unit quaternion, MuJoCo order), half sizes along the slab's x (the path), y (n) and
      z (u) (m). Left, right, floor and ceiling of each merged piece, then the entry cap.
    slab_kind: (W,) index into ``SLAB_KINDS``. slab_segment: (W,) segment index, -1: cap.
    entry, entry_dir: (3,) entry point and unit direction (level). heading: (2,) its plan.
    exit, exit_dir: (3,) exit point and unit direction of the last piece.
    exit_halfwidth: channel_width / 2, m. floor_z: the entry's floor height, m.
  """

  centerline: np.ndarray
  centerline_s: np.ndarray
  piece_segment: np.ndarray
  length: float
  climb: float
  slabs: np.ndarray
  slab_kind: np.ndarray
  slab_segment: np.ndarray
  wall_thickness: float
  channel_width: float
  channel_height: float
  entry: np.ndarray
  entry_dir: np.ndarray
  heading: np.ndarray
  exit: np.ndarray
  exit_dir: np.ndarray
  exit_halfwidth: float
  floor_z: float
  clutter: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 6)))
  clutter_body: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
  dim: int = 3


def is_3d(obj: Any) -> bool:
  """Whether a maze or geometry is a 3-D one (``Maze3``/``Geometry3``): the static switch
  between the planar and the 3-D code (the planner's vector size, the slab walls)."""
  return isinstance(obj, (Maze3, Geometry3))


# ----------------------------------------------------------------------------------- parsing

def _segment(item: Any, i: int, source: str, w: float, h: float, t: float) -> Segment3:
  f = f"segments[{i}]"
  check(isinstance(item, dict), source, f, "must be a table like { line = 0.2, rise = 0.05 }")
  kinds = [k for k in KINDS if k in item]
  other = [k for k in item if k not in ("turn", "rise")]
  check(bool(kinds), source, f, (f"unknown segment kind {other[0]!r}" if other else
                                 "no segment kind") + " (expected line, arc, corner or shaft)")
  check(len(kinds) == 1, source, f, f"one kind per segment, got {' and '.join(kinds)}")
  kind = kinds[0]
  allowed = {"line": ("line", "rise"), "arc": ("arc", "turn", "rise"), "corner": ("corner",),
             "shaft": ("shaft",)}[kind]
  no_extra(item, allowed, source, f + ".")
  v = number(item, kind, source, f"{f}.{kind}")
  rise = number(item, "rise", source, f"{f}.rise", 0.0) if "rise" in allowed else 0.0
  if kind == "shaft":
    least = h + 2 * t
    check(abs(v) >= least, source, f"{f}.shaft", f"|rise| must be >= channel_height + 2 "
          f"wall_thickness = {least:g} m ({limits.MIN_SHAFT_RISE_WHY}), got {v:g}")
    check(abs(v) <= limits.MAX_RISE, source, f"{f}.shaft",
          f"|rise| must be <= {limits.MAX_RISE:g} m ({limits.MAX_RISE_WHY}), got {v:g}")
    return Segment3("shaft", rise=v)
  if kind == "corner":
    check(v != 0 and abs(v) <= 135, source, f"{f}.corner",
          f"must be in [-135, 135] and != 0, got {v:g}")
    return Segment3("corner", turn=v)
  if kind == "line":
    check(v > 0, source, f"{f}.line", f"must be > 0, got {v:g}")
    seg = Segment3("line", run=v, rise=rise)
  else:
    turn = number(item, "turn", source, f"{f}.turn")
    check(v > w / 2 + t, source, f"{f}.arc", f"radius must be > channel_width/2 + "
          f"wall_thickness = {w / 2 + t:g} (else the inner wall folds), got {v:g}")
    check(0 < abs(turn) <= 180, source, f"{f}.turn",
          f"|turn| must be in (0, 180], got {turn:g}")
    seg = Segment3("arc", run=v * math.radians(abs(turn)), radius=v, turn=turn, rise=rise)
  check(abs(rise) <= limits.MAX_RISE, source, f"{f}.rise",
        f"|rise| must be <= {limits.MAX_RISE:g} m ({limits.MAX_RISE_WHY}), got {rise:g}")
  problem = limits.slope_problem(seg.slope, h)
  check(problem is None, source, f"{f}.rise", problem or "")
  return seg


def _level(s: Segment3) -> bool:
  return s.kind in ("line", "arc") and s.rise == 0.0


def parse(data: dict, source: str) -> Maze3:
  """A validated ``Maze3`` from a parsed ``format = 2`` TOML table; raises ``MazeError``
  naming the source and the field."""
  no_extra(data, _TOP, source, "")
  fmt = data.get("format")
  check(isinstance(fmt, int) and not isinstance(fmt, bool) and fmt == FORMAT, source,
        "format", f"must be {FORMAT} for a 3-D maze, got {fmt!r}")
  check("name" in data, source, "name", "missing")
  for key in ("name", "description"):
    check(isinstance(data.get(key, ""), str), source, key, "must be a string")
  w, h, t = (number(data, k, source, k) for k in ("channel_width", "channel_height",
                                                   "wall_thickness"))
  check(limits.channel_problem(w) is None, source, "channel_width", limits.channel_problem(w))
  check(limits.channel_height_problem(h) is None, source, "channel_height",
        limits.channel_height_problem(h))
  field, problem = limits.wall_problem(t, limits.MIN_WALL_HEIGHT) or ("", None)
  check(problem is None, source, field, problem or "")
  origin, heading, arc_step, items = header(data, source, 3)
  segs = tuple(_segment(item, i, source, w, h, t) for i, item in enumerate(items))
  check(segs[0].kind == "line" and segs[0].rise == 0.0, source, "segments[0]",
        "must be a level line (the peg starts on it)")
  check(segs[-1].kind in ("line", "arc"), source, f"segments[{len(segs) - 1}]",
        "must be a line or an arc (the exit)")
  for i, s in enumerate(segs):
    nb = (segs[i - 1], segs[i + 1]) if 0 < i < len(segs) - 1 else None
    if s.kind == "corner":
      check(nb is not None and all(_level(x) for x in nb), source, f"segments[{i}]",
            "a corner must sit between two level lines or arcs")
    if s.kind == "shaft":
      check(nb is not None and all(x.kind == "line" for x in nb), source, f"segments[{i}]",
            "a shaft must sit between two lines (level or ramps)")
  maze = Maze3(data["name"], data.get("description", ""), w, h, t, origin, heading, segs,
               arc_step, source)
  validate(maze)
  return maze


def to_toml(maze: Maze3) -> str:
  """The TOML text of ``maze``: ``maze.parse(tomllib.loads(to_toml(m)), m.source) == m``."""
  def val(v: Any) -> str:
    if isinstance(v, tuple):
      return "[" + ", ".join(val(x) for x in v) + "]"
    return json.dumps(v, ensure_ascii=False) if isinstance(v, str) else repr(float(v))

  out = [f"format = {FORMAT}"] + [f"{k} = {val(getattr(maze, k))}" for k in _TOP[1:-1]]
  out.append("segments = [")
  for s in maze.segments:
    rise = f", rise = {val(s.rise)}" if s.rise != 0.0 else ""
    body = {"line": f"line = {val(s.run)}{rise}", "corner": f"corner = {val(s.turn)}",
            "arc": f"arc = {val(s.radius)}, turn = {val(s.turn)}{rise}",
            "shaft": f"shaft = {val(s.rise)}"}[s.kind]
    out.append(f"  {{ {body} }},")
  out.append("]")
  return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------------- geometry

def _unit2(angle: Any) -> np.ndarray:
  return np.stack([np.cos(angle), np.sin(angle)], -1)


def _centerline(maze: Maze3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """Vertices (P, 3), piece segment ids (P-1,) and the plan heading of each piece (P-1,), rad."""
  p, h = np.array(maze.origin, float), math.radians(maze.heading)
  pts, ids, heads = [p], [], []
  for i, s in enumerate(maze.segments):
    turn = math.radians(s.turn)
    new: list[np.ndarray] = []
    if s.kind == "line":
      new = [p + np.array([*(s.run * _unit2(h)), s.rise])]
    elif s.kind == "shaft":
      new = [p + np.array([0.0, 0.0, s.rise])]
    elif s.kind == "arc":
      sign, n = math.copysign(1.0, turn), math.ceil(abs(s.turn) / maze.arc_step - 1e-9)
      left = np.array([-math.sin(h), math.cos(h)])
      centre = p[:2] + sign * s.radius * left
      k = np.arange(1, n + 1) / n
      ang = h + turn * k
      plan = centre - sign * s.radius * np.stack([-np.sin(ang), np.cos(ang)], -1)
      new = list(np.concatenate([plan, (p[2] + s.rise * k)[:, None]], -1))
    heads += [h + turn * (j + 0.5) / len(new) for j in range(len(new))] if s.kind == "arc" \
        else [h] * len(new)
    h += turn
    pts, ids = pts + new, ids + [i] * len(new)
    p = pts[-1]
  return np.array(pts), np.array(ids, int), np.array(heads, float)


def _frames(pts: np.ndarray, heads: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """Unit tangent d, horizontal left normal n and u = d x n (each (K, 3)) of the pieces."""
  piece = np.diff(pts, axis=0)
  d = piece / np.linalg.norm(piece, axis=-1, keepdims=True)
  plan = np.linalg.norm(d[:, :2], axis=-1)
  hd = np.where(plan[:, None] > 1e-9, d[:, :2] / np.maximum(plan, 1e-300)[:, None],
                _unit2(heads))
  n = np.stack([-hd[:, 1], hd[:, 0], np.zeros(len(d))], -1)
  return d, n, np.cross(d, n)


def _mat2quat(r: np.ndarray) -> np.ndarray:
  """Unit quaternion (w, x, y, z) of a rotation matrix (3, 3) (Shepperd's method)."""
  tr = np.trace(r)
  if tr > 0:
    s = 2.0 * math.sqrt(tr + 1.0)
    q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
  else:
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
    q = [0.0] * 4
    q[0] = (r[k, j] - r[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (r[j, i] + r[i, j]) / s
    q[1 + k] = (r[k, i] + r[i, k]) / s
  q = np.array(q)
  return q / np.linalg.norm(q) * (1.0 if q[0] >= 0 else -1.0)


def _miter(pts: np.ndarray, a_in: np.ndarray, a_out: np.ndarray, off: float) -> np.ndarray:
  """Vertices offset by ``off`` along the miter of the normals a_in, a_out (each (P, 3))."""
  return pts + off * (a_in + a_out) / (1.0 + np.sum(a_in * a_out, -1, keepdims=True))


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
  return np.arccos(np.clip(np.sum(a * b, -1), -1.0, 1.0))


def build(maze: Maze3) -> Geometry3:
  """Centre line, slabs and exit of a (valid) 3-D maze; see ``Geometry3``."""
  w, hh, t = maze.channel_width, maze.channel_height, maze.wall_thickness
  pts, ids, heads = _centerline(maze)
  d, n, u = _frames(pts, heads)
  ext = np.concatenate([[pts[0] - (w / 2 + t / 2) * d[0]], pts])
  d, n, u = (np.concatenate([[a[0]], a]) for a in (d, n, u))   # the entry extension piece
  ids_ext = np.concatenate([[0], ids])
  pair = lambda a: (np.concatenate([[a[0]], a]), np.concatenate([a, [a[-1]]]))  # in, out
  (d_in, d_out), (n_in, n_out), (u_in, u_out) = pair(d), pair(n), pair(u)
  keep = np.ones(len(ext), bool)  # merge straight-through joints: fewer slabs
  keep[1:-1] = ((np.sum(d_in[1:-1] * d_out[1:-1], -1) < 1 - 1e-12)
                | (np.sum(n_in[1:-1] * n_out[1:-1], -1) < 1 - 1e-12))
  turn_n, turn_u = _angle(n_in, n_out), _angle(u_in, u_out)
  verts = np.flatnonzero(keep)
  rows, kinds, segs = [], [], []
  offsets = {"left": (n_in, n_out, w / 2 + t / 2), "right": (n_in, n_out, -(w / 2 + t / 2)),
             "floor": (u_in, u_out, -(hh / 2 + t / 2)), "ceiling": (u_in, u_out, hh / 2 + t / 2)}
  for kind, (a_in, a_out, off) in offsets.items():
    v = _miter(ext, a_in, a_out, off)
    side = kind in ("left", "right")
    opened = np.tan(np.minimum(turn_u if side else turn_n, math.radians(150)) / 2) * (
        (hh / 2 + t) if side else (w / 2 + t))
    for a, b in zip(verts[:-1], verts[1:]):
      k = b - 1  # the piece ending at b (pieces a..b-1 are collinear)
      frame = np.stack([d[k], n[k], u[k]], -1)
      half_len = 0.5 * np.linalg.norm(v[b] - v[a]) + t / 2 + max(opened[a], opened[b])
      size = [half_len, t / 2, hh / 2 + t] if side else [half_len, w / 2 + t, t / 2]
      rows.append([*(0.5 * (v[a] + v[b])), *_mat2quat(frame), *size])
      kinds.append(SLAB_KINDS.index(kind))
      segs.append(int(ids_ext[k]))
  frame0 = np.stack([d[0], n[0], u[0]], -1)
  rows.append([*ext[0], *_mat2quat(frame0), t / 2, w / 2 + t, hh / 2 + t])
  kinds.append(SLAB_KINDS.index("cap"))
  segs.append(-1)
  e_out = d[-1]
  return Geometry3(
      centerline=pts, piece_segment=ids,
      centerline_s=np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0),
                                                                   axis=-1))]),
      length=float(sum(s.length for s in maze.segments)),
      climb=float(pts[:, 2].max() - pts[:, 2].min()), slabs=np.array(rows, float),
      slab_kind=np.array(kinds, int), slab_segment=np.array(segs, int), wall_thickness=t,
      channel_width=w, channel_height=hh, entry=pts[0].copy(), entry_dir=d[0].copy(),
      heading=_unit2(math.radians(maze.heading)), exit=pts[-1].copy(), exit_dir=e_out.copy(),
      exit_halfwidth=w / 2, floor_z=float(pts[0, 2] - hh / 2))


def slab_corners(slabs: np.ndarray) -> np.ndarray:
  """The 8 corners (W, 8, 3) of each slab box, m."""
  signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
  rot = np.stack([_quat2mat(q) for q in slabs[:, 3:7]])
  return slabs[:, None, :3] + np.einsum("wij,wkj->wki", rot, signs[None] * slabs[:, None, 7:])


def _quat2mat(q: np.ndarray) -> np.ndarray:
  w, x, y, z = q
  return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def seg_seg(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
  """Distance (...) between 3-D segments [a0, a1] and [b0, b1], broadcast (..., 3), m
  (the clamped closest-point solution, Ericson 2005, Sec. 5.1.9)."""
  d1, d2, r = a1 - a0, b1 - b0, a0 - b0
  a, e, f = np.sum(d1 * d1, -1), np.sum(d2 * d2, -1), np.sum(d2 * r, -1)
  c, b = np.sum(d1 * r, -1), np.sum(d1 * d2, -1)
  den = a * e - b * b
  s = np.where(den > 1e-20, np.clip((b * f - c * e) / np.where(den > 1e-20, den, 1.0), 0, 1), 0.0)
  tt = (b * s + f) / np.maximum(e, 1e-300)
  s = np.where(tt < 0, np.clip(-c / np.maximum(a, 1e-300), 0, 1),
               np.where(tt > 1, np.clip((b - c) / np.maximum(a, 1e-300), 0, 1), s))
  tt = np.clip(tt, 0, 1)
  return np.linalg.norm(a0 + s[..., None] * d1 - b0 - tt[..., None] * d2, axis=-1)


def _self_intersection(maze: Maze3, geom: Geometry3) -> tuple[int, int] | None:
  """Segment pair (i, j) where the channel comes too close to itself, or None.

  The 2-D rule (``maze._self_intersection`` (b)) on 3-D pieces with c = max(w, H) + 2 t:
  pieces more than pi/2 c apart along the path are at least c apart (a conservative
  clearance: a channel stacked over another needs H + 2t, one beside it w + 2t). Folds of
  short pieces between sharp turns are refused by ``validate``'s turn rule.
  """
  c = max(maze.channel_width, maze.channel_height) + 2 * maze.wall_thickness
  pts, ids, s = geom.centerline, geom.piece_segment, geom.centerline_s
  close = seg_seg(pts[:-1, None], pts[1:, None], pts[None, :-1], pts[None, 1:]) < c * (1 - 1e-9)
  far = (s[None, :-1] - s[1:, None] >= math.pi / 2 * c) & (ids[:, None] != ids[None, :])
  pairs = [(ids[i], ids[j]) for i, j in zip(*np.nonzero(close & far))]
  return tuple(sorted(map(int, min(pairs, key=lambda p: (max(p), min(p)))))) if pairs else None


def validate(maze: Maze3) -> Geometry3:
  """The geometry of ``maze`` after the whole-path checks; raises ``MazeError``.

  Slab budget (``limits.MAX_WALLS`` scene slots), no joint turning by more than 150 deg, a
  straight piece between two sharp (> 45 deg) turns at least c = max(w, H) + 2 t long (else
  its walls fold), no self-intersection (``_self_intersection``), every slab corner within
  ``limits.REACH`` of the Panda's base axis in plan and every centre-line point within
  ``limits.REACH_Z`` in height (``scene.solve_ik`` reaches them with the peg vertical).
  """
  src, w, hh, t = maze.source, maze.channel_width, maze.channel_height, maze.wall_thickness
  n_pieces = sum(math.ceil(abs(s.turn) / maze.arc_step - 1e-9) if s.kind == "arc" else
                 int(s.kind != "corner") for s in maze.segments)
  check(4 * n_pieces + 1 <= limits.MAX_WALLS, src, "arc_step", f"{maze.arc_step:g} deg makes "
        f"{n_pieces} centre-line pieces, {4 * n_pieces + 1} slabs, more than "
        f"{limits.MAX_WALLS} scene slots: raise arc_step")
  geom = build(maze)
  dvec = np.diff(geom.centerline, axis=0)
  dvec /= np.linalg.norm(dvec, axis=-1, keepdims=True)
  cos = np.sum(dvec[:-1] * dvec[1:], -1)
  sharp = np.flatnonzero(cos < math.cos(math.radians(150.0)))
  check(not len(sharp), src, f"segments[{geom.piece_segment[sharp[0] + 1]}]" if len(sharp)
        else "", "the path turns by more than 150 deg at one point (lower arc_step)")
  c = max(w, hh) + 2 * t
  turns = np.concatenate([[0.0], np.degrees(np.arccos(np.clip(cos, -1, 1))), [0.0]])
  piece_len = np.diff(geom.centerline_s)
  for k in np.flatnonzero((turns[:-1] > 45) & (turns[1:] > 45) & (piece_len < c)):
    check(False, src, f"segments[{geom.piece_segment[k]}]", f"{piece_len[k]:.4f} m between "
          f"two sharp turns, shorter than max(channel_width, channel_height) + 2 "
          f"wall_thickness = {c:g} m (its walls fold into the channel)")
  pair = _self_intersection(maze, geom)
  check(pair is None, src, "segments",
        f"path intersects itself (segment {pair[0]} and segment {pair[1]})" if pair else "")
  corners = slab_corners(geom.slabs)
  r = np.linalg.norm(corners[..., :2], axis=-1).max(-1), np.linalg.norm(corners[..., :2],
                                                                          axis=-1).min(-1)
  out = np.flatnonzero((r[1] < limits.REACH[0]) | (r[0] > limits.REACH[1]))
  if len(out):
    k = out[0]
    field = f"segments[{geom.slab_segment[k]}]" if geom.slab_segment[k] >= 0 else "origin"
    check(False, src, field, f"a wall reaches r = {r[0][k] if r[0][k] > limits.REACH[1] else r[1][k]:.2f} m, "
          f"outside the Panda's reach ({limits.REACH[0]:.2f} m <= r <= "
          f"{limits.REACH[1]:.2f} m from the base axis)")
  z = geom.centerline[:, 2]
  bad = np.flatnonzero((z < limits.REACH_Z[0]) | (z > limits.REACH_Z[1]))
  if len(bad):
    k = int(bad[0])
    field = "origin" if k == 0 else f"segments[{geom.piece_segment[k - 1]}]"
    check(False, src, field, f"centre line at z = {z[k]:.3f} m, outside the heights the "
          f"Panda reaches with the peg vertical ({limits.REACH_Z[0]:g} <= z <= "
          f"{limits.REACH_Z[1]:g} m, {limits.REACH_Z_WHY})")
  return geom


def slot_fields(n: int, geometry: Geometry3) -> dict[str, np.ndarray]:
  """Pose, size, bounding radius and local AABB of ``n`` box wall slots holding the slabs
  (the rest parked), the fields ``window.wall_fields`` gives a planar maze's walls."""
  slabs = np.asarray(geometry.slabs, float)
  if len(slabs) > n:
    raise ValueError(f"n_walls: maze needs {len(slabs)} wall slots (slabs), scene has {n}")
  from mjx_explorer.world import window as window_lib  # noqa: PLC0415 (window imports MuJoCo)
  pos = np.tile([0.0, 0.0, window_lib.PARK_Z], (n, 1))
  quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
  size = np.tile([0.001, 0.001, 0.001], (n, 1))
  pos[:len(slabs)], quat[:len(slabs)], size[:len(slabs)] = slabs[:, :3], slabs[:, 3:7], slabs[:, 7:]
  aabb = np.concatenate([np.zeros((n, 3)), size], -1)
  return {"pos": pos, "quat": quat, "size": size, "rbound": np.linalg.norm(size, axis=-1),
          "aabb": aabb}


def progress(geom: Geometry3, xyz: Any) -> np.ndarray:
  """Polyline length (...,) of the centre-line point closest to points (..., 3), m."""
  p = np.asarray(xyz, float)[..., None, :]
  a, ab = geom.centerline[:-1], np.diff(geom.centerline, axis=0)
  u = np.clip(np.sum((p - a) * ab, -1) / np.sum(ab * ab, -1), 0.0, 1.0)
  k = np.argmin(np.linalg.norm(p - a - u[..., None] * ab, axis=-1), -1)
  u_k = np.take_along_axis(u, k[..., None], -1)[..., 0]
  return geom.centerline_s[k] + u_k * np.diff(geom.centerline_s)[k]


# --------------------------------------------------------------------------------- generator

def _sample(rng: np.random.Generator, name: str, n_segments: tuple[int, int],
            channel_width: float, channel_height: float, wall_thickness: float,
            shaft_prob: float, ramp_prob: float, max_slope: float) -> Maze3:
  """One random 3-D maze, not yet validated (see ``generate``)."""
  n = int(rng.integers(n_segments[0], n_segments[1] + 1))
  phi, r = math.radians(rng.uniform(-60.0, 60.0)), rng.uniform(0.45, 0.62)
  heading = math.degrees(phi) + rng.choice([-90.0, 90.0]) + rng.uniform(-20.0, 20.0)
  z0 = rng.uniform(0.10, 0.16)
  segs = [Segment3("line", run=float(rng.uniform(0.08, 0.14)))]
  least_shaft = channel_height + 2 * wall_thickness
  for i in range(1, n):
    last = i == n - 1
    slope = math.tan(math.radians(rng.uniform(5.0, max_slope))) * rng.choice([-1.0, 1.0])
    if not last and segs[-1].kind == "line" and rng.random() < shaft_prob:
      segs.append(Segment3("shaft", rise=float(rng.uniform(least_shaft, least_shaft + 0.04)
                                               * rng.choice([-1.0, 1.0]))))
      segs.append(Segment3("line", run=float(rng.uniform(0.08, 0.14))))
    elif rng.random() < ramp_prob:
      run = float(rng.uniform(0.08, 0.18))
      segs.append(Segment3("line", run=run, rise=run * slope))
    elif rng.random() < 0.5:
      segs.append(Segment3("line", run=float(rng.uniform(0.06, 0.16))))
    else:
      radius, turn = float(rng.uniform(0.07, 0.14)), float(rng.uniform(30.0, 120.0)
                                                           * rng.choice([-1.0, 1.0]))
      run = radius * math.radians(abs(turn))
      rise = run * slope if rng.random() < ramp_prob else 0.0
      segs.append(Segment3("arc", run=run, radius=radius, turn=turn, rise=rise))
  if segs[-1].kind == "shaft":
    segs.append(Segment3("line", run=0.1))
  return Maze3(name, "random 3-D maze (maze3d.generate)", channel_width, channel_height,
               wall_thickness, (r * math.cos(phi), r * math.sin(phi), z0), float(heading),
               tuple(segs))


def generate(seed: int, *, n_segments: tuple[int, int] = (3, 5), channel_width: float = 0.045,
             channel_height: float = 0.07, wall_thickness: float = 0.01,
             shaft_prob: float = 0.25, ramp_prob: float = 0.5, max_slope: float = 25.0,
             min_climb: float = 0.0, max_tries: int = 2000) -> Maze3:
  """A random valid 3-D maze by rejection sampling, deterministic in ``seed``, named
  ``gen3-<seed>``: a first level line, then lines, ramps (slope 5 deg to ``max_slope``, up
  or down), level arcs and helices, and shafts (probability ``shaft_prob`` after a line,
  |rise| between the least a shaft may have and 40 mm more), until it validates; the
  centre line climbs at least ``min_climb`` m (``Geometry3.climb``)."""
  rng = np.random.default_rng(seed)
  name = f"gen3-{seed}"
  for _ in range(max_tries):
    maze = _sample(rng, name, n_segments, channel_width, channel_height, wall_thickness,
                   shaft_prob, ramp_prob, max_slope)
    try:
      geom = validate(maze)
    except MazeError:
      continue
    if geom.climb >= min_climb:
      return maze
  raise RuntimeError(f"generate({name}): no valid 3-D maze in {max_tries} tries; relax the "
                     "options")
