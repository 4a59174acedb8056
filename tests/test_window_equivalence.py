"""The equivalence sweep's verdict (study/equivalence.py; scripts/window_equivalence.py and
backend_equivalence.py are its entry points) on hand-made tables: the window is held to the
full scene's own 1 um sensitivity, and overflows always fail."""

import numpy as np
import pytest

import one_line
from mjx_explorer.study import equivalence as weq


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


def test_the_backend_study_compares_c_as_the_variant_of_mjx():
  full = _cmp(["success", "success", "success", "success"], FULL, FULL)
  tables = {"mjx": _table(FULL, [10.0, 20.0, 5.0, 8.0]),
            "c": _table(["success"] * 4, [10.0, 20.0, 5.0, 8.0]),
            "shift+": _table(FULL, [10.0, 20.5, 5.0, 8.0]),
            "shift-": _table(FULL, [10.0, 19.8, 5.0, 8.0])}
  assert weq.backend_compare(tables) == full
  assert not weq.passed(full)  # C changed an outcome that no shift changed


@pytest.mark.parametrize("main, argv, flag", [
    (weq.window_main, ["x.toml", "--window", "0"], "--window"),
    (weq.window_main, ["x.toml", "--shift", "um"], "--shift"),
    (weq.window_main, ["missing.toml"], "missing.toml"),
    (weq.backend_main, ["missing.toml", "--out", "/nonexistent/x"], "missing.toml"),
])
def test_bad_input_is_one_line_naming_it(main, argv, flag, capsys):
  one_line.assert_one_line(main, argv, flag, capsys)
