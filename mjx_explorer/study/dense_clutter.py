"""Writes mazes/maze1_cluttered_dense.toml: maze 1 with many ordinary screws along its path
(issue 24, ledger hypothesis H12; docs/FIDELITY.md).

Kato et al. 2022 (Sec. IV-A, Fig. 6 bottom) say only that screws were "added along the path"
"to add soft resistance". They give no count, size or mass, so these come from ordinary screws
and a stated rule, never from the cluttered maze's results (that maze validates):

- Count: a handful per part, as a photograph of such a setup shows: 4 screws on each of the
  four straight parts and 2 on each of the two arcs, 20 in all (``PER_PART``).
- Screws: ISO 4762 socket head cap screws, steel (7850 kg/m^3), M4-M6, 16-30 mm long
  (``CATALOGUE``). Mass from the standard's nominal dimensions: the head a cylinder of d_k x k
  less its hexagon socket (s across flats, depth t), the shank a cylinder of the pitch
  diameter d - 0.6495 P over the length l (``mass``): 2.3 g (M4 x 16) to 8.5 g (M6 x 30).
- Collision shape: a capsule of the shank's radius d / 2 spanning the screw's overall length
  l + k (the head, 1.4-1.7 d wide, is not modelled: the peg meets it as a shank).
- Floor friction: steel on PLA, mu = 0.4 (the middle of 0.3-0.5).
- Place: each screw's arc length uniform within its part (the first 50 mm clear of the start),
  its angle to the channel uniform in [-90, 90) deg, its offset uniform within what the channel
  leaves it; redrawn where it would touch a wall or another screw (1 mm clearance). Seed 24.

  python scripts/dense_clutter.py            # writes the maze file
  python scripts/dense_clutter.py --check    # exit 1 if the file differs from what it writes
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from mjx_explorer.world import maze as maze_lib

OUT = maze_lib.MAZE_DIR / "maze1_cluttered_dense.toml"
SEED = 24
PER_PART = {"line": 4, "arc": 2}
FLOOR_MU = 0.4
STEEL = 7850.0  # kg/m^3
START_CLEAR = 0.05  # m of the path kept free in front of the peg's start
GAP = 0.001  # m: clearance to walls and other screws at the start

# ISO 4762 nominal dimensions, mm: d, pitch P, head diameter d_k, head height k, socket s, t.
ISO4762 = {"M4": (4.0, 0.7, 7.0, 4.0, 3.0, 2.0), "M5": (5.0, 0.8, 8.5, 5.0, 4.0, 2.5),
           "M6": (6.0, 1.0, 10.0, 6.0, 5.0, 3.0)}
CATALOGUE = (("M4", 16.0), ("M4", 20.0), ("M4", 25.0), ("M5", 16.0), ("M5", 20.0),
             ("M5", 25.0), ("M6", 20.0), ("M6", 25.0), ("M6", 30.0))
"""(size, length l in mm) of the screws drawn from, equally likely."""


def mass(size: str, length_mm: float) -> float:
  """kg: head cylinder less the hexagon socket, plus the shank at the pitch diameter (steel)."""
  d, p, dk, k, s, t = ISO4762[size]
  head = math.pi / 4 * dk**2 * k - math.sqrt(3) / 2 * s**2 * t
  shank = math.pi / 4 * (d - 0.6495 * p) ** 2 * length_mm
  return STEEL * (head + shank) * 1e-9


def _parts(maze: maze_lib.Maze) -> list[tuple[str, float, float]]:
  out, s = [], 0.0
  for seg in maze.segments:
    if seg.kind != "corner":
      out.append((seg.kind, s, s + seg.length))
    s += seg.length
  return out


def _clear(geom: maze_lib.Geometry, row: np.ndarray, placed: list[np.ndarray]) -> bool:
  """Whether a screw (its geometry row) keeps GAP from every wall and placed screw."""
  def seg(r):
    x, y, rad, half, yaw, _ = r
    u = half * np.array([math.cos(yaw), math.sin(yaw)])
    return np.array([x, y]) - u, np.array([x, y]) + u, rad
  a0, a1, rad = seg(row)
  walls = geom.walls
  d = maze_lib._seg_seg(a0[None], a1[None], walls[:, :2], walls[:, 2:])
  if np.any(d < rad + geom.wall_thickness / 2 + GAP):
    return False
  for other in placed:
    b0, b1, rb = seg(other)
    if maze_lib._seg_seg(a0, a1, b0, b1) < rad + rb + GAP:
      return False
  return True


def draw(base: maze_lib.Maze, seed: int = SEED) -> tuple[maze_lib.Clutter, ...]:
  """The screws of the dense clutter (module docstring), in path order."""
  rng = np.random.default_rng(seed)
  w = base.channel_width
  geom = maze_lib.build(dataclasses.replace(base, clutter=()))
  items, rows = [], []
  for kind, s0, s1 in _parts(base):
    lo = max(s0, START_CLEAR)
    for _ in range(PER_PART[kind]):
      for _ in range(10000):
        size, l_mm = CATALOGUE[rng.integers(len(CATALOGUE))]
        d = ISO4762[size][0]
        radius = d / 2e3
        length = (l_mm + ISO4762[size][3] - d) / 1e3  # between the capsule's sphere centres
        at = float(rng.uniform(lo + 0.01, s1 - 0.01))
        angle = float(rng.uniform(-90.0, 90.0))
        band = w / 2 - radius - length / 2 * abs(math.sin(math.radians(angle))) - GAP
        if band <= 0:
          continue
        offset = float(rng.uniform(-band, band))
        c = maze_lib.Clutter(at=round(at, 4), offset=round(offset, 4), radius=radius,
                             length=round(length, 4), angle=round(angle, 1),
                             mass=round(mass(size, l_mm), 5), friction=FLOOR_MU)
        row = np.asarray(maze_lib._clutter_row(geom, c))
        if _clear(geom, row, rows):
          items.append((c, f"{size} x {l_mm:g}"))
          rows.append(row)
          break
      else:
        raise RuntimeError(f"no room for a screw in the {kind} at {s0:.3f}-{s1:.3f} m")
  order = sorted(range(len(items)), key=lambda i: items[i][0].at)
  return tuple(items[i] for i in order)


def text(seed: int = SEED) -> str:
  """The maze file: maze 1's path (mazes/maze1.toml) with the drawn screws."""
  base = maze_lib.load_shipped("maze1")
  screws = draw(base, seed)
  head = [
      "# Written by scripts/dense_clutter.py (do not edit by hand): maze 1 with 20 ordinary screws",
      "# along its path (issue 24, ledger H12). Kato et al. 2022, Sec. IV-A: 'screws added along",
      "# the path', 'to add soft resistance'; the paper gives no count, size or mass, so these are",
      "# ISO 4762 steel screws M4-M6 x 16-30 mm, 4 per straight part and 2 per arc, masses from the",
      "# standard's dimensions, floor friction steel on PLA 0.4 (the script's docstring).",
  ]
  maze = dataclasses.replace(
      base, name="maze1_cluttered_dense",
      description=("Experiment 2 (Kato et al. 2022, Sec. IV-A) with many screws: maze 1's path "
                   "with 20 ISO 4762 steel screws (M4-M6, 16-30 mm; 4 per straight part, 2 per "
                   "arc) lying on the floor, real mass and steel-on-PLA floor friction "
                   "(scripts/dense_clutter.py)"),
      clutter=tuple(c for c, _ in screws))
  body = maze_lib.to_toml(maze).split("\n[[clutter]]\n")
  out = "\n".join(head) + "\n" + body[0]
  for (c, label), chunk in zip(screws, body[1:]):
    out += f"\n[[clutter]]  # {label} mm, {c.mass * 1e3:.1f} g\n" + chunk
  return out


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--check", action="store_true")
  args = ap.parse_args(argv)
  new = text()
  if args.check:
    if OUT.read_text(encoding="utf-8") != new:
      print(f"{OUT}: differs from scripts/dense_clutter.py's output", file=sys.stderr)
      return 1
    return 0
  OUT.write_text(new, encoding="utf-8")
  maze_lib.load(OUT)  # it must load
  print(OUT)
  return 0


if __name__ == "__main__":
  sys.exit(main())
