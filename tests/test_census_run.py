"""The census driver (study/census_run.py, viz/census.py; scripts/census.py is its entry
point): flags, grouping into batches, one-line errors. The full census against its oracle is
tests/test_regression.py's slow test_full_census_is_text_identical_but_seconds."""

import numpy as np
import pytest

from mjx_explorer.study import census_run
from mjx_explorer.study.census import Case
from mjx_explorer.viz import census as census_cli


def test_wall_slots_take_the_least_allowed_count_that_holds_the_maze():
  need = census_run.wall_slots("maze1")
  assert census_run.wall_slots("maze1", (need - 1, need + 3, need + 9)) == need + 3
  assert census_run.wall_slots("maze1", (need - 1,)) == need  # none holds it: its own count
  assert census_run.slot_list("16, 32,56") == (16, 32, 56)


def test_cases_run_in_groups_through_run_planned(monkeypatch):
  calls = []

  def fake(cfg, planned, size, on_batch=None, **_):
    calls.append((cfg.scene.n_walls, cfg.planner, len(planned), size))
    for start in range(0, len(planned), size):
      part = planned[start:start + size]

      class Batch:
        real = part
      n = len(part)
      met = {"outcome": np.zeros(n, np.int32), "x_final": np.zeros((n, 2)),
             "duration": np.full(n, 1.0), "ct": np.ones(n)}
      on_batch(Batch, met, None)

  monkeypatch.setattr(census_run.batches_lib, "run_planned", fake)
  cases = [Case("l_corner", seed=i) for i in range(3)] + [Case("maze1", seed=i) for i in range(2)]
  results, traces = census_run.run_cases(cases, "robust", batch=2, log=lambda s: None,
                                         slots=(64,))
  assert traces == {}
  assert [r["outcome"] for r in results] == ["success"] * 5
  # one wall-slot count for every maze: one group of 5 in batches of 2 lanes
  assert calls == [(64, "robust", 5, 2)]
  calls.clear()
  census_run.run_cases(cases, batch=2, log=lambda s: None)
  assert sorted(c[2] for c in calls) == [2, 3]  # each maze its own wall slots


@pytest.mark.parametrize("argv, flag", [
    (["census", "--batch", "x"], "--batch"),
    (["--slots", "a", "census"], "--slots"),
    (["replay", "--case", "{x"], "--case"),
    (["replay", "--case", '{"maze": "maze1", "colour": 1}'], "--case"),
    (["compare", "--robot", "arm"], "--robot"),
])
def test_bad_flags_are_one_line_naming_the_flag(argv, flag, capsys, tmp_path):
  with pytest.raises(SystemExit) as err:
    code = census_cli.main(argv)
    raise SystemExit(code)
  assert err.value.code == 2
  lines = capsys.readouterr().err.strip().splitlines()
  assert len(lines) == 1 and flag in lines[0], lines
