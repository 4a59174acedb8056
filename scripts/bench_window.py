"""The wall window in ``scripts/benchmark.py``: mazes of a given wall count and the tables.

``size_maze(walls, folder)`` writes maze 1 with its arcs cut into finer chords (a smaller
``arc_step``) so that it has about ``walls`` walls (the most walls <= the target of the
``arc_step`` values tried; 10 walls: maze 1 at ``arc_step`` 90 has 13, the fewest this layout
gives). The centre line, the start and the peg's first metres are maze 1's, so each row of
the cost-versus-size table runs the same motion and differs only in how many walls the scene
carries. ``window_table`` and ``size_table`` render the rows that ``benchmark.py`` measured.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Sequence

import bench_report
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


def window_table(rows: Sequence[dict]) -> str:
  """Windowed explorer beside bare full-scene MJX (and MuJoCo C where measured)."""
  rows = [r for r in rows if "windowed" in r]
  if not rows:
    return ""
  lines = ["Wall window, same instances and batch, measured in the same interleaved rounds: "
           "the windowed explorer (`SceneConfig(window=K)`, K wall slots refilled every N "
           "control steps) against the bare MJX step of the full scene (a slot per wall).", "",
           "| walls | window K / every N | batch | windowed explorer env-steps/s "
           "| windowed / bare full | windowed / full explorer | windowed / MuJoCo C "
           "| overflows | windowed compile (s) |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
  for r in rows:
    w = r["windowed"]
    c = r.get("mujoco_c", {}).get("env_steps_per_s")
    lines.append(
        f"| {r['n_walls']} {r['wall_geom']} | {r['window']} / {r['window_every']} "
        f"| {r['batch']} | {bench_report.rate(w['env_steps_per_s'])} "
        f"| {r['ratio_window']:.2f} "
        f"| {w['env_steps_per_s'] / r['explorer']['env_steps_per_s']:.2f} "
        f"| {'-' if c is None else format(w['env_steps_per_s'] / c, '.2f')} "
        f"| {r['check_window']['overflow']} | {w['compile_s']:.1f} |")
  return "\n".join(lines)


def size_table(rows: Sequence[dict]) -> str:
  """Cost per env-step against the maze's wall count, full scene and windowed."""
  if not rows:
    return ""
  base = rows[0]
  lines = ["Cost against maze size (maze 1 with finer arc chords, `bench_window.size_maze`), "
           "one batch, each row timed side by side (bare full scene, full explorer, windowed "
           "explorer); 'vs first row' is the windowed explorer's time per env-step relative "
           "to the smallest maze's:", "",
           "| maze walls | batch | bare full env-steps/s | full explorer env-steps/s "
           "| windowed explorer env-steps/s | windowed / bare full | windowed / full explorer "
           "| windowed time per step vs first row | overflows |",
           "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for r in rows:
    w, e, b = (r[k]["env_steps_per_s"] for k in ("windowed", "explorer", "bare"))
    lines.append(
        f"| {r['maze_walls']} | {r['batch']} | {bench_report.rate(b)} | {bench_report.rate(e)} "
        f"| {bench_report.rate(w)} | {w / b:.2f} | {w / e:.2f} "
        f"| {base['windowed']['env_steps_per_s'] / w:.2f} | {r['check_window']['overflow']} |")
  return "\n".join(lines)
