"""Physical limits of user input: what a maze and a start must satisfy for the physics to mean
anything (NumPy-free, no MuJoCo).

The peg is the paper's (30 mm diameter, ``robot.PEG_RADIUS``; a test keeps the two equal). A
channel narrower than the peg plus ``CLEARANCE`` jams it at the entry; a start whose peg lies
more than ``START_TOLERANCE`` inside a wall is not a start in the maze (the contact solver
ejects it, possibly out of the channel, and the run may count a success it never earned);
chords finer than the wall budget make thousands of walls (memory and minutes to validate).
"""

from __future__ import annotations

import math
from typing import Sequence

PEG_DIAMETER = 0.030
"""m: the paper's peg (Kato et al. 2022, Sec. IV: 30 mm); ``robot.PEG_RADIUS`` is half of it."""
CLEARANCE = 0.002
"""m: the smallest free width a channel must leave beside the peg (both sides together)."""
MAX_CHANNEL_WIDTH = 0.15
"""m: the widest channel, five peg diameters: wider, no wall is within the peg's reach and
the maze is no constraint; it also catches a width given in mm."""
MAX_CHANNEL_WIDTH_WHY = ("five peg diameters: wider, no wall is within the peg's reach; also "
                         "catches a width in mm")
START_TOLERANCE = 0.002
"""m: how far the peg may start inside a wall, a few times the contact's penetration under
load: the contact pushes it back into the channel (the +-8 mm starts of the studies touch the
walls of a 45 mm channel by 0.5 mm, the tuning tests' +-4 mm those of a 35 mm one by 1.5 mm);
farther, the start is not in the maze."""
MIN_WALL_HEIGHT = 0.01
"""m: walls lower than this pass under the peg's body (its bottom rides 2 mm above the floor,
``scene.PEG_CLEARANCE``): the peg would slide over them and out of the maze."""
MIN_WALL_THICKNESS = 0.002
"""m: thinner walls are not a rigid constraint for the 1 kHz contact solver."""
MAX_WALL_THICKNESS = 0.05
"""m: five times the shipped 10 mm walls: thicker ones are no printed maze (and a thickness
given in mm, 10, is caught here rather than as a self-intersecting path)."""
MAX_WALL_HEIGHT = 0.2
"""m: five times the shipped 40 mm walls: the peg's contact with a wall is within 25 mm of
the floor, so a taller wall changes nothing but the model; a height in mm is caught here."""
MAX_HEADING_TURNS = 360.0
"""deg: the largest |heading| of a maze's entry: one full turn (beyond about 1e16 deg, sine
and cosine keep no digit of the angle and the walls are garbage)."""
MAX_WALLS = 1024
"""Walls one maze may have (the shipped mazes need at most 40; long mazes for the wall window
of issue 17 about 640): it bounds the time and memory of ``validate`` (pieces x walls
distances) and of a full scene (one geom slot per wall and instance), so that a tiny
``arc_step`` fails in one line instead of running for minutes."""
MAX_CLUTTER = 32
"""Screws one maze may have (scene slots of every instance, like the walls)."""
SCREW_MASS = (0.0005, 0.1)
"""kg, exclusive below: the mass of one screw of the clutter (``maze.Clutter.mass``). An M2 x 10
steel screw weighs about 0.4 g, and below 0.5 g the 1 ms step's armature (``scene``: 1 g on
each slide) would be most of the screw's inertia; an M10 x 100 weighs about 70 g, so more than
100 g is no screw (or a mass given in grams)."""
SCREW_MASS_WHY = ("an M2 x 10 screw weighs 0.4 g, below that the solver's 1 g armature "
                  "dominates", "an M10 x 100 screw weighs 70 g: heavier is no screw (grams?)")
SCREW_FRICTION = (0.0, 2.0)
"""Sliding friction coefficient of a screw on the floor (``maze.Clutter.friction``), exclusive
below: steel on PLA is about 0.3-0.5; 0 is no dry contact, and 2 is beyond rubber on rubber
(the world field ``friction``'s bound)."""
SCREW_FRICTION_WHY = ("0 is a frictionless contact, which steel on a printed plate is not",
                      "steel on PLA is about 0.3-0.5; 2 is beyond rubber on rubber")
MAX_PIECES = (MAX_WALLS - 1) // 2
"""Centre-line pieces (chords and lines) of one maze: each gives a wall on either side."""


MAX_DURATION = 3600.0
"""s: the longest episode a study may ask for: 45 times the paper's longest (80 s on maze 1),
an hour of 1 kHz control steps (3.6 M; the step counter is an int32, and the traces and the
compute grow with it). Longer episodes are a typo, not an experiment."""
MAX_DURATION_WHY = "an hour at 1 kHz, 45x the paper's longest episode; world/limits.py"
MAX_HEADING = 45.0
"""deg: the largest start heading offset from the channel's direction. The studies use
+-6 deg; beyond 45 deg the first motion drives into a side wall rather than along the
channel, and at 180 deg the peg starts backwards, out of the entry."""
MAX_HEADING_WHY = "beyond 45 deg the peg starts into a side wall, not along the channel"


def channel_problem(channel_width: float) -> str | None:
  """Why a channel of ``channel_width`` (m) cannot hold the peg, or None."""
  least = PEG_DIAMETER + CLEARANCE
  if not channel_width >= least:
    return (f"must be >= {least:g} m (the {PEG_DIAMETER * 1e3:g} mm peg plus "
            f"{CLEARANCE * 1e3:g} mm clearance), got {channel_width:g}")
  if channel_width > MAX_CHANNEL_WIDTH:
    return (f"must be <= {MAX_CHANNEL_WIDTH:g} m ({MAX_CHANNEL_WIDTH_WHY}), "
            f"got {channel_width:g}")
  return None


def wall_problem(thickness: float, height: float) -> tuple[str, str] | None:
  """(field, why) of walls too thin or too low to hold the peg in the channel, or None."""
  if not thickness >= MIN_WALL_THICKNESS:
    return "wall_thickness", f"must be >= {MIN_WALL_THICKNESS:g} m, got {thickness:g}"
  if thickness > MAX_WALL_THICKNESS:
    return "wall_thickness", (f"must be <= {MAX_WALL_THICKNESS:g} m (five times the shipped "
                              f"10 mm walls; a thickness in mm?), got {thickness:g}")
  if not height >= MIN_WALL_HEIGHT:
    return "wall_height", (f"must be >= {MIN_WALL_HEIGHT:g} m (lower walls pass under the "
                           f"peg), got {height:g}")
  if height > MAX_WALL_HEIGHT:
    return "wall_height", (f"must be <= {MAX_WALL_HEIGHT:g} m (five times the shipped 40 mm "
                           f"walls; a height in mm?), got {height:g}")
  return None


def max_lateral(channel_width: float) -> float:
  """Largest start offset |lateral| (m) across a channel of ``channel_width`` (m)."""
  return channel_width / 2 - PEG_DIAMETER / 2 + START_TOLERANCE


def start_problem(channel_width: float, lateral: Sequence[float]) -> str | None:
  """Why start offsets in [lo, hi] (m) leave the channel of ``channel_width`` (m), or None."""
  most = max_lateral(channel_width)
  worst = max(abs(float(x)) for x in lateral)
  if worst > most + 1e-12:
    return (f"a start {worst:g} m off the centre line puts the peg outside the "
            f"{channel_width * 1e3:g} mm channel (|lateral| <= {most:g} m: half the channel "
            f"minus the peg radius plus {START_TOLERANCE * 1e3:g} mm)")
  return None


def pieces(turns: Sequence[float], arc_step: float, n_lines: int) -> int:
  """Centre-line pieces of a maze: its lines plus ceil(|turn| / arc_step) chords per arc (deg)."""
  return n_lines + sum(math.ceil(abs(t) / arc_step - 1e-9) for t in turns)


def _bounded(value: float | None, bounds: tuple[float, float], why: tuple[str, str],
             unit: str) -> str | None:
  if value is None:
    return None
  if not value > bounds[0]:
    return f"must be > {bounds[0]:g}{unit} ({why[0]}), got {value:g}"
  if value > bounds[1]:
    return f"must be <= {bounds[1]:g}{unit} ({why[1]}), got {value:g}"
  return None


def screw_mass_problem(mass: float | None) -> str | None:
  """Why a screw of ``mass`` (kg) is no screw of the clutter, or None (None: the scene's)."""
  return _bounded(mass, SCREW_MASS, SCREW_MASS_WHY, " kg")


def screw_friction_problem(mu: float | None) -> str | None:
  """Why ``mu`` is no screw-on-floor friction coefficient, or None (None: the scene's)."""
  return _bounded(mu, SCREW_FRICTION, SCREW_FRICTION_WHY, "")


# ------------------------------------------------------------------- 3-D mazes (format = 2)

PEG_LENGTH = 0.055
"""m: the peg's overall length, 2 (r + l) of ``robot.PEG_RADIUS`` and ``PEG_HALF_LENGTH``
(a test keeps them equal); the peg is held vertical in a 3-D maze (fixed tool orientation)."""
MIN_CHANNEL_HEIGHT = PEG_LENGTH + CLEARANCE
"""m: the least free height of a 3-D channel: the vertical peg plus ``CLEARANCE`` (a level
channel; a ramp needs more: ``slope_problem``). In a shaft the same height is horizontal and
only needs the peg's diameter: the minimum shaft section is PEG_DIAMETER + CLEARANCE both
ways, which ``channel_problem`` and this bound already give."""
MAX_CHANNEL_HEIGHT = 0.2
"""m: five times the shipped 40 mm walls, as ``MAX_WALL_HEIGHT``: a taller channel is no
constraint on the peg (and a height in mm is caught)."""
MAX_SLOPE = 30.0
"""deg: the steepest ramp or helix. A peg pushed along a slope of angle theta slides up it
(rather than jamming on the floor's normal) when tan(theta) < 1 / mu: at 30 deg for every
mu < 1.73 (nominal 0.4); steeper climbs are vertical shafts (``shaft``), which the planner
explores by bouncing (docs/MAZES_3D.md). 30 deg also keeps the printed ceiling within the
usual 45 deg overhang of a 3-D printer."""
MAX_SLOPE_WHY = ("a peg pushed along it slides up only while tan(slope) < 1/mu: 30 deg holds "
                 "for mu < 1.73; steeper climbs are shafts")
MIN_SHAFT_RISE_WHY = ("shorter, the channels below and above the shaft overlap: the shaft's "
                      "walls fold into them")
MAX_RISE = 0.25
"""m: the largest |rise| of one segment: the Panda's vertical reach band ``REACH_Z`` is 0.25 m
high, so a larger rise leaves it (and a rise in mm is caught here)."""
MAX_RISE_WHY = "the height band the Panda reaches with the peg vertical is 0.25 m"
REACH = (0.30, 0.78)
"""m: the planar distance from the Panda's base axis that every wall endpoint must keep."""
REACH_Z = (0.05, 0.30)
"""m: the heights of the centre line (the peg's centre) of a 3-D maze. ``scene.solve_ik``
with the peg vertical (``scene.ROT_DOWN``) reaches every planar radius of ``REACH``
(0.30-0.78 m, at azimuths -70, 0 and 70 deg) for z in [0.05, 0.30] m; at z = 0.40 m the
outer radius 0.78 m is no longer reached (tests/test_maze3d.py checks the shipped mazes by
IK)."""
REACH_Z_WHY = "scene.solve_ik reaches r in [0.30, 0.78] m there"


def channel_height_problem(height: float) -> str | None:
  """Why a 3-D channel of free ``height`` (m) cannot hold the vertical peg, or None."""
  if not height >= MIN_CHANNEL_HEIGHT:
    return (f"must be >= {MIN_CHANNEL_HEIGHT:g} m (the {PEG_LENGTH * 1e3:g} mm vertical peg "
            f"plus {CLEARANCE * 1e3:g} mm clearance), got {height:g}")
  if height > MAX_CHANNEL_HEIGHT:
    return (f"must be <= {MAX_CHANNEL_HEIGHT:g} m (five times the shipped 40 mm walls; a "
            f"height in mm?), got {height:g}")
  return None


def slope_problem(slope_deg: float, height: float) -> str | None:
  """Why a ramp or helix of ``slope_deg`` (deg) in a channel of ``height`` (m) cannot be
  explored by the vertical peg, or None: slope <= ``MAX_SLOPE`` and the tilted channel's
  height across the path holds the peg, D sin + L cos + clearance <= height."""
  if slope_deg > MAX_SLOPE:
    return f"slope {slope_deg:.1f} deg, more than {MAX_SLOPE:g} deg ({MAX_SLOPE_WHY})"
  th = math.radians(slope_deg)
  need = PEG_DIAMETER * math.sin(th) + PEG_LENGTH * math.cos(th) + CLEARANCE
  if need > height + 1e-12:
    return (f"slope {slope_deg:.1f} deg: the vertical peg needs a channel_height of "
            f"{need:.4f} m across the tilted channel, got {height:g}")
  return None
