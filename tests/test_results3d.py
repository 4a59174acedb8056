"""The 3-D mazes' result tables (issue 29; docs/MAZES_3D.md "Results"): the sweep table's
counts, Wilson intervals and means from rows written here by hand, and ``abort_place``'s
reading of a position in the helix (which piece, how far from a chord joint, towards which
wall), against the helix's own geometry. No compile; tests/test_doc_tables.py re-renders the
committed tables from their data."""

from __future__ import annotations

import csv
import gzip
import math

import numpy as np
import pytest

from mjx_explorer.study import mazes3d, stats
from mjx_explorer.world import maze as maze_lib

HELIX = maze_lib.MAZE_DIR / "3d" / "helix.toml"


def _helix():
  mz = maze_lib.load(HELIX)
  return mz, maze_lib.build(mz)


def test_a_chord_vertex_is_at_a_joint_and_mid_chord_is_not():
  mz, g = _helix()
  for k in range(2, 13):  # the helix's chord vertices (entry line first)
    p = mazes3d.abort_place(mz, g, g.centerline[k])
    assert p["kind"] == "helix" and p["from_joint"] == pytest.approx(0.0, abs=1e-12)
    assert p["s"] == pytest.approx(g.centerline_s[k])
  mid = 0.5 * (g.centerline[5] + g.centerline[6])
  p = mazes3d.abort_place(mz, g, mid)
  half = 0.5 * np.linalg.norm(g.centerline[6] - g.centerline[5])
  assert p["piece"] == 5 and p["from_joint"] == pytest.approx(half)


def test_the_inner_wall_of_the_right_hand_helix_is_towards_its_axis():
  """The helix turns right (turn -180 deg): its axis is to the right of the path; a point
  moved towards the axis is towards the inner wall (+), away from it outwards (-); a point
  lifted is above the centre line."""
  mz, g = _helix()
  entry = g.centerline[1]  # the helix's first vertex; its axis: 0.10 m to the right (east)
  axis = entry[:2] + np.array([0.10, 0.0])
  mid = 0.5 * (g.centerline[6] + g.centerline[7])
  towards = (axis - mid[:2]) / np.linalg.norm(axis - mid[:2])
  inner = mazes3d.abort_place(mz, g, mid + 0.005 * np.array([*towards, 0.0]))
  outer = mazes3d.abort_place(mz, g, mid - 0.005 * np.array([*towards, 0.0]))
  up = mazes3d.abort_place(mz, g, mid + np.array([0.0, 0.0, 0.004]))
  assert inner["inner"] == pytest.approx(0.005, abs=2e-4)
  assert outer["inner"] == pytest.approx(-0.005, abs=2e-4)
  assert up["up"] == pytest.approx(0.004 * math.cos(math.atan(0.06 / (math.pi * 0.1))),
                                   abs=2e-4)


def _write(path, rows):
  cols = ["maze", "k_max", "k_min", "outcome", "ct", "ed", "f_avg", "dx_max", "n_bounces",
          "x_final_x", "x_final_y", "x_final_z"]
  with gzip.open(path, "wt", newline="") as f:
    w = csv.writer(f)
    w.writerow(cols)
    for r in rows:
      w.writerow([r.get(c, "") for c in cols])


def test_the_sweep_table_counts_and_intervals(tmp_path):
  mz, g = _helix()
  abort_at = g.centerline[4]
  rows = [{"maze": "mazes/3d/helix.toml", "k_max": 1000.0, "k_min": 300.0, "outcome": o,
           "ct": ct, "ed": 0.5, "f_avg": f, "dx_max": 0.01, "n_bounces": 2,
           "x_final_x": abort_at[0], "x_final_y": abort_at[1], "x_final_z": abort_at[2]}
          for o, ct, f in (("success", 10.0, 2.0), ("success", 12.0, 4.0),
                           ("error", float("nan"), 9.0), ("timeout", float("nan"), 3.0))]
  _write(tmp_path / "r.csv.gz", rows)
  meta = {"data": "peg=r.csv.gz"}
  table = mazes3d.sweep_table(tmp_path, meta).splitlines()
  assert len(table) == 3
  cells = [c.strip() for c in table[2].strip("|").split("|")]
  lo, hi = stats.wilson(2, 4)
  assert cells[:7] == ["helix", "peg", "self-tuning", "4",
                       f"2/4 = 50.0 % [{100 * lo:.1f}, {100 * hi:.1f}]", "1", "1"]
  assert cells[7] == "11.0 ± 12.7"  # sd sqrt(2), t(0.975, 1) = 12.706, n = 2
  assert cells[9].startswith("4.5 ± ")
  # the abort sits on a chord vertex: at a joint (the rows name the maze from the repo root)
  aborts = mazes3d.aborts_table(maze_lib.MAZE_DIR.parent, {"data": f"peg={tmp_path / 'r.csv.gz'}"})
  cells = [c.strip() for c in aborts.splitlines()[2].strip("|").split("|")]
  lines = aborts.splitlines()
  assert len(lines[0].split("|")) == len(lines[1].split("|")) == len(lines[2].split("|"))
  assert cells[:5] == ["helix", "peg", "self-tuning", "1", "helix 1"]
  assert cells[6].startswith("1/1 [") and cells[-1] == "2"
