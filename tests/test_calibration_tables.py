"""The tables of docs/CALIBRATION.md (study/calibration_tables.py; scripts/sensitivity.py and
validation_table.py are its entry points), on the regression oracle's sweep rows."""

from pathlib import Path

import pytest

import one_line
from mjx_explorer.study import calibration_tables as ct

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "tests" / "data" / "regression" / "sweep_small_results.csv"
CONFIG = ROOT / "examples" / "sweep_small.toml"


def test_sensitivity_writes_the_main_effects_of_the_configs_factors(tmp_path, capsys):
  table = tmp_path / "t" / "sensitivity.md"
  assert ct.sensitivity_main(["--config", str(CONFIG), "--results", str(SWEEP),
                              "--table", str(table)]) == 0
  text = table.read_text()
  assert text.strip() == capsys.readouterr().out.strip()
  assert "| factor |" in text and "friction" in text


def test_validation_rows_count_every_start_of_a_maze_and_profile(tmp_path, capsys):
  one = tmp_path / "results.csv"
  lines = SWEEP.read_text().splitlines()
  head = lines[0].split(",")
  j = head.index("maze")
  one.write_text("\n".join([lines[0]] + [",".join(r.split(",")[:j] + ["maze2"]
                                                   + r.split(",")[j + 1:])
                                         for r in lines[1:]]) + "\n")
  assert ct.validation_main([f"all-maze2={one}"]) == 0
  rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| all-maze2 | maze2")]
  counts = {r.split("|")[3].strip(): int(r.split("|")[4].split("/")[1].split()[0]) for r in rows}
  k = (head.index("k_max"), head.index("k_min"))
  pairs = [(float(r.split(",")[k[0]]), float(r.split(",")[k[1]])) for r in lines[1:]]
  from mjx_explorer import params
  assert counts == {name: pairs.count((p["k_max"], p["k_min"]))
                    for name, p in params.PROFILES.items()}


@pytest.mark.parametrize("main, argv, flag", [
    (ct.validation_main, ["nominal"], "nominal"),
    (ct.validation_main, ["nominal=no/such/results.csv"], "no/such/results.csv"),
    (ct.sensitivity_main, ["--results", "no/such.csv"], "no/such.csv"),
    (ct.sensitivity_main, ["--confg", "x"], "--confg"),
])
def test_bad_input_is_one_line_naming_it(main, argv, flag, capsys):
  one_line.assert_one_line(main, argv, flag, capsys)
