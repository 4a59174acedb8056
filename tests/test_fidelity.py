"""The fidelity ledger's numbers (issue 24): the targets on hand-made candidates, and every
generated table of docs/FIDELITY.md equal to what its committed data give."""

import math

import pytest

from mjx_explorer.study import calibrate, fidelity

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _row(k=(4, 4, 4), n=4, f=(23.0, 18.0, 11.0), dx=(0.04, 0.10, 0.04)):
  row = {"round": "0", "candidate": "0", "distance": "0.1"}
  for p, kk, ff, d in zip(calibrate.PROFILES, k, f, dx):
    row.update({f"{p}_k": str(kk), f"{p}_n": str(n), f"{p}_f_avg": str(ff),
                f"{p}_dx_max": str(d), f"{p}_ct": "30.0", f"{p}_ed": "1.1"})
  return row


def test_targets_on_hand_made_candidates():
  """The paper's own Fig. 6 meets all four; each target fails on its own when broken."""
  assert fidelity.targets(_row())["met"] == 4
  t = fidelity.targets(_row(k=(2, 4, 3)))  # p_all = 0.5 * 1 * 0.75 = 0.375 < 0.5
  assert math.isclose(t["p_all"], 0.375) and t["met"] == 3
  assert fidelity.targets(_row(k=(3, 3, 4)))["p_all"] == pytest.approx(0.5625)
  assert not fidelity.targets(_row(f=(23.0, 18.0, 15.0)))["f_avg_within"]  # 36 % off
  assert fidelity.targets(_row(f=(23.0, 18.0, 14.8)))["f_avg_within"]  # 34.5 % off
  assert not fidelity.targets(_row(f=(17.0, 18.0, 11.0)))["order_f_avg"]
  assert not fidelity.targets(_row(dx=(0.11, 0.10, 0.04)))["order_dx_max"]


def test_calibration_distance_on_a_hand_made_case():
  """The calibration's objective D (study.calibrate.distance over profile_stats) on the
  paper's own numbers is zero; a profile that never completes costs w_complete (P_all = 0)
  plus CT and ED errors of 1 (they average over successes only), its F_avg still counted."""
  import numpy as np
  weights = {"complete": 1.0, "ct": 0.25, "ed": 0.25, "f_avg": 0.25, "dx_max": 0.25}

  def stats(p, ok):
    met = {m: np.full(4, calibrate.PAPER[p][m]) for m in calibrate.METRICS}
    return calibrate.profile_stats(np.full(4, ok), met)
  per = {p: stats(p, True) for p in calibrate.PROFILES}
  assert calibrate.distance(per, weights)["distance"] == pytest.approx(0.0, abs=1e-12)
  per["high"] = stats("high", False)
  d = calibrate.distance(per, weights)
  assert d["p_all"] == 0.0 and d["f_avg"] == 0.0
  assert d["distance"] == pytest.approx(1.0 + 0.25 * (1 / 3) + 0.25 * (1 / 3))


FIDELITY = "docs/FIDELITY.md"


def test_generated_sections_equal_their_data():
  """Issue 26 item 5 for FIDELITY.md: every section with a meta file re-renders identically
  through the one registry (study.doc_tables; the same check as tests/test_doc_tables.py)."""
  from mjx_explorer.study import doc_tables
  metas = doc_tables.metas(ROOT, doc=FIDELITY)
  assert {m["kind"] for m in metas} >= {"fidelity-candidates", "fidelity-effects",
                                       "sweep-effects", "fidelity-validation"}
  for meta in metas:
    assert doc_tables.read_written(meta, ROOT) == doc_tables.render(meta, ROOT), \
        f"{meta['name']}: run python scripts/fidelity_report.py"
  text = (ROOT / FIDELITY).read_text(encoding="utf-8")
  import re
  assert sorted(re.findall(r"^<!-- fidelity:([\w.-]+) -->$", text, re.M)) == \
      sorted(m["name"] for m in metas), "a fidelity: section without its meta (or one missing)"


def test_force_gap_table_counts_the_targets_on_a_hand_made_history():
  """``force_gap_table``: a candidate at the paper's forces that completes nothing counts for
  "within 35 %" but not for the largest completing F_avg; one that completes with low forces
  counts for P_all only; the baseline is left out."""
  from mjx_explorer.study import fidelity as fid
  def row(cand, k, f, dx):
    r = {"round": "0", "candidate": str(cand)}
    for p, fp, dp in zip(fid.PROFILES, f, dx):
      r.update({f"{p}_k": str(k), f"{p}_n": "4", f"{p}_f_avg": str(fp), f"{p}_dx_max": str(dp)})
    return r
  hist = [row(-1, 4, (23, 18, 11), (0.04, 0.1, 0.04)),      # the baseline: never counted
          row(0, 0, (24, 17, 12), (0.04, 0.10, 0.04)),      # the paper's forces, no completion
          row(1, 4, (6, 4, 3), (0.02, 0.03, 0.02))]         # completes, forces far below
  line = fid.force_gap_table([("h", hist)]).splitlines()[2]
  cells = [c.strip() for c in line.strip("|").split("|")]
  assert cells[1:3] == ["2", "1"]                           # 2 candidates, 1 with P_all >= 0.5
  assert cells[3] == "6 (26%) / 4 (22%) / 3 (27%)"          # completing rows only
  assert cells[4:] == ["1", "2", "2", "0"]                  # within 35 %, order, dx, all four
