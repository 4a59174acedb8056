"""The equivalence sweep's verdict (scripts/window_equivalence.py) on hand-made tables: the
window is held to the full scene's own 1 um sensitivity, and overflows always fail."""

import importlib.util
from pathlib import Path

import numpy as np

_PATH = Path(__file__).resolve().parents[1] / "scripts" / "window_equivalence.py"
_spec = importlib.util.spec_from_file_location("window_equivalence", _PATH)
weq = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(weq)


def _table(outcomes, ct, overflow=0):
  n = len(outcomes)
  return {"index": np.arange(n)[::-1].copy(), "outcome": np.array(outcomes[::-1]),
          "ct": np.array(ct[::-1], float), "ed": np.zeros(n), "f_avg": np.zeros(n),
          "dx_max": np.zeros(n), "window_overflow": np.full(n, overflow)}


FULL = ["success", "success", "error", "success"]


def _cmp(window, shift_plus, shift_minus, window_ct=(10.0, 20.0, 5.0, 8.0), overflow=0):
  return weq.compare({"full": _table(FULL, [10.0, 20.0, 5.0, 8.0]),
                      "window": _table(window, list(window_ct), overflow),
                      "shift+": _table(shift_plus, [10.0, 20.5, 5.0, 8.0]),
                      "shift-": _table(shift_minus, [10.0, 19.8, 5.0, 8.0])})


def test_sensitivity_counts_and_verdict():
  # Instance 3 flips under the +1 um shift: rounding-sensitive. The window flips instance 2.
  cmp = _cmp(["success", "success", "success", "success"],
             ["success", "success", "error", "error"], FULL)
  assert cmp["sensitive"] == [3] and cmp["window_differs"] == [2]
  assert cmp["robust_differs"] == [2] and cmp["shift_counts"] == [1, 0]
  assert not weq.passed(cmp)  # 1 outcome changed, the -1 um shift changed none
  # Both shifts change one outcome: the window's one change is within them.
  cmp = _cmp(["success", "success", "success", "success"],
             ["success", "success", "error", "error"], ["error", "success", "error", "success"])
  assert cmp["shift_counts"] == [1, 1] and weq.passed(cmp)


def test_metrics_beyond_the_shifts_and_the_tolerance_fail_and_overflows_fail():
  shifts = (["success", "success", "error", "error"], ["error", "success", "error", "success"])
  # Instance 1 (robust, all complete): the shifts move CT by 0.5 s; the window by 0.4 s.
  assert weq.passed(_cmp(FULL, *shifts, window_ct=(10.0, 20.4, 5.0, 8.0)))
  cmp = _cmp(FULL, *shifts, window_ct=(10.0, 21.0, 5.0, 8.0))
  assert cmp["max_diff"]["window"]["ct"] == 1.0 and not weq.within(cmp, "ct")
  assert not weq.passed(cmp)
  assert not weq.passed(_cmp(FULL, *shifts, overflow=1))
