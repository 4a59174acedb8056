"""The per-maze table of H12 and the validations (study/clutter.py, docs/FIDELITY.md) on a
hand-made results table: counts, Wilson intervals, Student-t means, the paper's column, and
the contact-time reading's columns (H14) only where the rows hold them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as scipy_stats

from mjx_explorer import params as params_lib
from mjx_explorer.study import clutter
from mjx_explorer.study import stats


def _table(contact: bool) -> dict:
  rows = {k: [] for k in ("maze", "k_max", "k_min", "outcome", "duration", "f_avg", "dx_max",
                          "f_peak", "f_avg_contact", "contact_share")}
  for maze in ("maze1", "maze2"):
    for profile, p in params_lib.PROFILES.items():
      for i in range(4):
        rows["maze"].append(maze)
        rows["k_max"].append(p["k_max"])
        rows["k_min"].append(p["k_min"])
        rows["outcome"].append("error" if (profile == "high" and i < 3) else "success")
        rows["duration"].append(10.0 + i)
        rows["f_avg"].append(2.0 + i)
        rows["dx_max"].append(0.01 * (i + 1))
        rows["f_peak"].append(20.0)
        rows["f_avg_contact"].append(10.0 + 2 * i)
        rows["contact_share"].append(0.25)
  t = {k: np.asarray(v) for k, v in rows.items()}
  if not contact:
    t.pop("f_avg_contact")
    t.pop("contact_share")
  return t


def test_rows_count_intervals_means_and_the_paper():
  t = _table(contact=False)
  lines = clutter.header(t) + clutter.rows_of("nominal", t)
  assert lines[:2] == clutter.HEADER
  assert len(lines) == 2 + 6  # two mazes held, three profiles each; the others are skipped
  high = lines[2].split(" | ")
  lo, hi = stats.wilson(1, 4)
  assert high[3] == f"1/4 [{lo:.2f}, {hi:.2f}]"
  assert high[4] == "3 (11.0)"  # three aborts, at 10, 11, 12 s
  half = scipy_stats.t.ppf(0.975, 3) * np.std([2, 3, 4, 5], ddof=1) / 2
  assert high[5] == f"3.5 [{3.5 - half:.1f}, {3.5 + half:.1f}]"
  assert lines[2].endswith(f"| {clutter.PAPER[('maze1', 'high')]} |")
  assert lines[-1].endswith("| success, dx_max ~0.04 |")  # maze 2, self-tuning


@pytest.mark.parametrize("contact", [True, False])
def test_the_contact_reading_columns_appear_only_where_the_rows_hold_them(contact):
  t = _table(contact)
  lines = clutter.header(t) + clutter.rows_of("s", t)
  cells = {len(line.split("|")) for line in lines}
  assert len(cells) == 1  # header, rule and rows agree
  assert ("F_avg contact (N)" in lines[0]) is contact
  if contact:
    assert lines[2].split(" | ")[6].startswith("13.0 [")  # mean of 10, 12, 14, 16
    assert lines[2].split(" | ")[7] == "0.25 [0.25, 0.25]"
