"""The wall window in ``scripts/benchmark.py``: mazes of a given wall count and the tables.

``size_maze(walls, folder)`` writes maze 1 with its arcs cut into finer chords (a smaller
``arc_step``) so that it has about ``walls`` walls (the most walls <= the target of the
``arc_step`` values tried; 10 walls: maze 1 at ``arc_step`` 90 has 13, the fewest this layout
gives). The centre line, the start and the peg's first metres are maze 1's, so each row of
the cost-versus-size table runs the same motion and differs only in how many walls the scene
carries. Their tables are ``bench_report.window_table`` and ``bench_report.size_table``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mjx_explorer.world import maze as maze_lib

STEPS = (90.0, 60.0, 45.0, 30.0, 22.5, 15.0, 10.0, 7.5, 6.0, 5.0, 4.5, 3.6, 3.0, 2.5, 2.25,
         2.0, 1.8, 1.5, 1.25, 1.2, 1.0, 0.9, 0.75, 0.72, 0.6, 0.5, 0.45, 0.4, 0.36, 0.3)
"""``arc_step`` values tried (deg), coarse to fine."""


def size_maze(walls: int, folder: Path) -> tuple[Path, int]:
  """Maze 1 with the ``arc_step`` whose wall count is the largest <= ``walls`` (or the
  coarsest, if none is); written to ``folder``. Returns (path, its wall count)."""
  base = maze_lib.load_shipped("maze1")
  best = None
  for step in STEPS:
    m = dataclasses.replace(base, arc_step=step, name=f"maze1_step{step:g}")
    n = len(maze_lib.build(m).walls)
    if best is None or (n <= walls and n > best[1]):
      best = (m, n)
  m, n = best
  path = Path(folder) / f"{m.name}.toml"
  path.write_text(maze_lib.to_toml(m))
  return path, n
