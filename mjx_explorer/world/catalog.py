"""The maze catalogue: random mazes, and one resolver of maze specs (NumPy only).

A maze spec is a shipped name (``mazes/<name>.toml``), a TOML file path, or ``gen:<seed>``
for the generated maze ``generate(seed)`` (with a study's ``generator`` options, if any).
``resolve`` turns any spec into a ``Maze`` and ``geometry`` into its cached ``Geometry``.

The maze family (``family``) around any maze: another channel width and arc radii scaled,
with the centre-line length kept (the paper gives ED, not the layout: docs/CALIBRATION.md).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from mjx_explorer.world import maze as maze_lib


def resolve(spec: str, generator: tuple[tuple[str, Any], ...] = ()) -> maze_lib.Maze:
  """The maze of a spec; ``generator``: ``generate`` options (sorted pairs) for ``gen:<seed>``."""
  if spec.startswith("gen:"):
    return generate(int(spec[4:]), **dict(generator))
  return maze_lib.resolve(spec)


@functools.lru_cache(maxsize=4096)
def geometry(spec: str, generator: tuple[tuple[str, Any], ...] = (),
             channel_width: float | None = None,
             arc_scale: float | None = None) -> maze_lib.Geometry:
  """The geometry of a maze spec (cached; ``generator`` as in ``resolve``), or of its family
  member ``family(maze, channel_width, arc_scale)`` (validated) when either is given.

  Raises:
    MazeError: the family member is not a valid maze (walls cross, out of reach).
  """
  maze = resolve(spec, generator)
  if channel_width is None and arc_scale is None:
    return maze_lib.build(maze)
  return maze_lib.validate(family(maze, channel_width, arc_scale))


def family(maze: maze_lib.Maze, channel_width: float | None = None,
           arc_scale: float | None = None) -> maze_lib.Maze:
  """A member of the maze family around ``maze``: free channel width ``channel_width`` (m)
  and every arc radius times ``arc_scale``, the centre-line length kept.

  Scaling the radii by s changes the arcs' length from A to s A (the turns are kept), so
  every line is scaled by (L_lines + (1 - s) A) / L_lines: the optimal path length, the
  paper's ED (1.06 m for maze 1), stays. ``None``: the maze's own value.

  Raises:
    MazeError: a value outside the family (width <= 0, scale <= 0, lines that would vanish).
  """
  src = f"{maze.name} family"
  width = maze.channel_width if channel_width is None else float(channel_width)
  s = 1.0 if arc_scale is None else float(arc_scale)
  if not (math.isfinite(width) and width > 0.0):
    raise maze_lib.MazeError(f"{src}: channel_width: must be > 0 m, got {channel_width!r}")
  if not (math.isfinite(s) and s > 0.0):
    raise maze_lib.MazeError(f"{src}: arc_scale: must be > 0, got {arc_scale!r}")
  lines = sum(g.length for g in maze.segments if g.kind == "line")
  arcs = sum(g.length for g in maze.segments if g.kind == "arc")
  k = (lines + (1.0 - s) * arcs) / lines if lines > 0 else 1.0
  if k <= 0.05 or (lines == 0 and s != 1.0):
    raise maze_lib.MazeError(f"{src}: arc_scale: {s:g} leaves no straight line to keep the "
                             f"centre-line length {lines + arcs:.3f} m")
  segs = tuple(dataclasses.replace(g, length=g.length * k) if g.kind == "line" else
               dataclasses.replace(g, radius=g.radius * s, length=g.length * s)
               if g.kind == "arc" else g for g in maze.segments)
  return dataclasses.replace(maze, channel_width=width, segments=segs)


FIRST_LINE = 0.08
"""m: the shortest first line of a generated maze (the peg starts on it, clear of a turn);
``line_length``'s upper end must reach it."""


def _slots(geom) -> int:
  """Wall slots one maze fills: its walls, or a 3-D maze's slabs (``world.maze3d``)."""
  return len(geom.slabs) if getattr(geom, "dim", 2) == 3 else len(geom.walls)


def wall_slots(specs, multiple: int = 8, generator: tuple[tuple[str, Any], ...] = ()) -> int:
  """Wall slots for a set of mazes: the most walls of any, rounded up to ``multiple``."""
  most = max(_slots(geometry(s, generator)) for s in specs)
  return int(multiple * math.ceil(most / multiple))


def clutter_slots(specs, generator: tuple[tuple[str, Any], ...] = ()) -> int:
  """Clutter slots for a set of mazes: the most screws of any."""
  return max(len(geometry(s, generator).clutter) for s in specs)


def _sample(rng: np.random.Generator, name: str, n_segments: tuple[int, int], channel_width: float,
            wall_thickness: float, wall_height: float, corner_prob: float,
            line_length: tuple[float, float], arc_radius: tuple[float, float],
            arc_turn: tuple[float, float], corner_turn: float) -> maze_lib.Maze:
  """One random maze, not yet validated (see ``generate``)."""
  n = int(rng.integers(n_segments[0], n_segments[1] + 1))
  phi, r = math.radians(rng.uniform(-70.0, 70.0)), rng.uniform(0.42, 0.66)
  heading = math.degrees(phi) + rng.choice([-90.0, 90.0]) + rng.uniform(-20.0, 20.0)
  segs = [maze_lib.Segment("line", length=float(rng.uniform(max(FIRST_LINE, line_length[0]),
                                                            line_length[1])))]
  for i in range(1, n):
    sign = float(rng.choice([-1.0, 1.0]))
    if segs[-1].kind != "corner" and i < n - 1 and rng.random() < corner_prob:
      segs.append(maze_lib.Segment("corner", turn=sign * corner_turn))
    elif rng.random() < 0.5:
      segs.append(maze_lib.Segment("line", length=float(rng.uniform(*line_length))))
    else:
      radius, turn = float(rng.uniform(*arc_radius)), sign * float(rng.uniform(*arc_turn))
      segs.append(maze_lib.Segment("arc", length=radius * math.radians(abs(turn)), radius=radius, turn=turn))
  return maze_lib.Maze(name, "random maze (mjx_explorer.maze.generate)", channel_width, wall_thickness,
              wall_height, (r * math.cos(phi), r * math.sin(phi)), float(heading), tuple(segs))


def generate(seed: int | np.random.Generator, *, n_segments: tuple[int, int] = (3, 6),
             channel_width: float = 0.045, wall_thickness: float = 0.01, wall_height: float = 0.04,
             corner_prob: float = 0.3, line_length: tuple[float, float] = (0.06, 0.22),
             arc_radius: tuple[float, float] = (0.06, 0.15),
             arc_turn: tuple[float, float] = (30.0, 90.0), corner_turn: float = 90.0,
             min_x: float = 0.15, max_walls: int | None = 40, max_tries: int = 2000) -> maze_lib.Maze:
  """A random valid maze by rejection sampling, deterministic in ``seed``, named ``gen-<seed>``.

  n_segments is an inclusive range of segment counts; the first segment is a line of at least
  0.08 m; the entry lies in the reach annulus, heading roughly tangential to it; arcs turn
  +-arc_turn deg (m, deg). Every wall endpoint also has x >= min_x (m: the maze lies in front
  of the robot) and the maze has at most ``max_walls`` walls (scene wall slots) if given
  (default 40, the most a shipped maze needs, so batches of generated mazes stay cheap).
  """
  rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
  name = "gen-rng" if isinstance(seed, np.random.Generator) else f"gen-{seed}"
  for _ in range(max_tries):
    maze = _sample(rng, name, n_segments, channel_width, wall_thickness, wall_height,
                   corner_prob, line_length, arc_radius, arc_turn, corner_turn)
    try:
      geom = maze_lib.validate(maze)
    except maze_lib.MazeError:
      continue
    if geom.walls[:, 0::2].min() >= min_x and len(geom.walls) <= (max_walls or len(geom.walls)):
      return maze
  raise RuntimeError(f"generate({name}): no valid maze in {max_tries} tries; relax the options")


def generate_many(seed: int, n: int, **options: Any) -> list[maze_lib.Maze]:
  """``n`` random mazes with distinct seeds drawn from ``seed`` (each equals ``generate(s)``)."""
  seeds = np.random.default_rng(seed).choice(2**31 - 1, size=n, replace=False)
  return [generate(int(s), **options) for s in seeds]
