"""The passivity studies (study/passivity.py, viz/passivity.py; scripts/tank_pairs.py,
passivity_tables.py and passivity_figure.py are their entry points)."""


import numpy as np
import pytest

import one_line
from mjx_explorer.user_input import UserError
from mjx_explorer.study import passivity
from mjx_explorer.viz import passivity as passivity_fig
from pathlib import Path

SWEEP = Path(__file__).resolve().parent / "data" / "regression" / "sweep_small_results.csv"


def test_tables_group_the_rows_by_profile_and_count_them():
  rows = passivity.read_rows(SWEEP)
  lines = passivity.table(rows, by_maze=False).splitlines()[2:]
  n = sum(int(line.split("|")[6]) for line in lines)
  assert n == len(rows) and len(lines) == len({passivity.key(r, False) for r in rows})


def test_tables_refuse_a_results_file_without_the_tank_columns(tmp_path):
  bad = tmp_path / "results.csv"
  bad.write_text("maze,outcome\nmaze1,success\n")
  with pytest.raises(UserError, match="k_max"):
    passivity.read_rows(bad)


@pytest.mark.parametrize("main, argv, flag", [
    (passivity.tank_pairs_main, ["x.csv", "--set", "tank"], "--set"),
    (passivity.tank_pairs_main, ["x.csv", "--index", "a"], "--index"),
    (passivity.tables_main, ["missing.csv", "--by-maze"], "missing.csv"),
    (passivity_fig.main, ["--duration", "-1"], "--duration"),
])
def test_bad_input_is_one_line_naming_it(main, argv, flag, capsys):
  one_line.assert_one_line(main, argv, flag, capsys)


@pytest.mark.slow  # ~35 s; its lanes go through batches.make and a Runner, as the sweeps of
# test_sweep / test_regression do; test_doc_tables re-renders its committed lanes (passivity-figure-lanes)
def test_the_figure_runs_its_lanes_for_the_whole_duration(tmp_path):
  cfg, tr, rows = passivity.tank_lanes(duration=0.5)
  assert list(rows) == [label for label, _ in passivity.LANES]
  assert tr["tank"].shape == (50, 3)  # every EVERY-th of 500 steps, one column per lane
  np.testing.assert_allclose(tr["t"][-1], 0.5, atol=1e-4)  # float32 clock
  # the empty tank (lane 2) holds no energy
  assert float(np.abs(tr["tank"][:, 2]).max()) == 0.0
  fig = passivity_fig.tank_figure(tr, cfg.dt, "maze1")
  assert [len(a.lines) for a in fig.axes] == [3, 3, 4]
