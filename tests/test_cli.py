"""CLI: listing, validation and bad input (one line naming the field, exit 2, nothing written)."""

import json
import subprocess
import sys

import pytest

from mjx_explorer import cli


def test_mazes_lists_shipped_mazes_with_length(capsys):
  assert cli.main(["mazes"]) == 0
  out = capsys.readouterr().out
  line = next(l for l in out.splitlines() if l.startswith("maze1 "))
  assert "1.060" in line
  for name in ("maze1_cluttered", "maze2", "maze3"):
    assert name in out


def test_validate_broken_maze_file_one_line_nonzero(tmp_path):
  bad = tmp_path / "bad.toml"
  bad.write_text('name = "bad"\ndescription = ""\nchannel_width = -0.01\nwall_thickness = 0.01\n'
                 'wall_height = 0.04\norigin = [0.5, 0.0]\nheading = 0.0\n'
                 'segments = [{ line = 0.1 }]\n')
  out = subprocess.run([sys.executable, "-m", "mjx_explorer.cli", "validate", str(bad)],
                       capture_output=True, text=True, timeout=120)
  assert out.returncode == 2
  lines = [l for l in out.stderr.splitlines() if "error" in l]
  assert len(lines) == 1 and "bad.toml" in lines[0] and "channel_width" in lines[0]


@pytest.mark.parametrize("name, text, field", [
    ("list.json", "[1, 2]", "params: expected a table"),
    ("broken.json", "{\"k_max\": ", "broken.json: Expecting value"),
    ("broken.toml", "k_max = = 3", "broken.toml: syntax: invalid TOML"),
    ("unknown.toml", "[params]\nkmax = 3.0", "kmax: unknown parameter"),
    ("missing.json", None, "cannot read"),
])
def test_run_bad_params_file_is_one_line_and_writes_nothing(tmp_path, capsys, name, text, field):
  path = tmp_path / name
  if text is not None:
    path.write_text(text)
  out = tmp_path / "run"
  assert cli.main(["run", "--robot", "peg", "--params", str(path), "--out", str(out)]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and err[0].startswith(f"mjx-explorer: error: {path}") and field in err[0]
  assert not out.exists()


@pytest.mark.parametrize("argv, field", [
    (["--set", "k_min=2000"], "k_min"),
    (["--set", "k_max=-5"], "k_max"),
    (["--set", "f_low=9"], "f_low"),
    (["--profile", "medium"], "profile"),
    (["--maze", "nosuchmaze"], "nosuchmaze"),
    (["--set", "k_maxx=5"], "k_maxx"),
    (["--set", "reading=3"], "reading"),
    (["--set", "reading=1", "--planner", "robust"], "reading"),
])
def test_run_bad_parameters_fail_before_compute_and_write_nothing(tmp_path, capsys, argv, field):
  out = tmp_path / "run"
  assert cli.main(["run", "--robot", "peg", "--out", str(out), *argv]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and err[0].startswith("mjx-explorer: error:") and field in err[0]
  assert not out.exists()


@pytest.mark.slow  # two 40 s runs, each compiled (the suite's budget); the rules: test_planner_robust
def test_run_planner_robust_completes_where_the_paper_planner_aborts(tmp_path):
  """maze2 (curves), high impedance, peg, centred start, nominal contact: the literal
  planner aborts at 60 N (wall-following in a curve), `--planner robust` completes;
  metrics.json names the planner."""
  common = ["run", "--robot", "peg", "--maze", "maze2", "--profile", "high", "--no-plot",
            "--quiet", "--duration", "40"]
  outcomes = {}
  for planner in ("paper", "robust"):
    out = tmp_path / planner
    assert cli.main([*common, "--planner", planner, "--out", str(out)]) == 0
    result = json.loads((out / "metrics.json").read_text())
    assert result["planner"] == planner
    outcomes[planner] = result["profiles"]["high"]["instances"][0]["outcome"]
  assert outcomes == {"paper": "error", "robust": "success"}, outcomes
