"""Bad input through the command line (issue 15): every case is one line naming the file or
flag and the field, exit code 2, no traceback and nothing written, before any compile.

The table runs through ``cli.main`` in this process (one jax start for all), each case in its
own folder whose file listing is compared before and after; two cases run end to end in a
subprocess (and show that the warp lines are gone from stdout). Classes of the issue:
inputs that ran and misled, failures that left debris, tracebacks, unbounded work.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from mjx_explorer import cli
from mjx_explorer import user_input
from mjx_explorer.world import limits
from mjx_explorer.world import maze as maze_lib

L_CORNER = (maze_lib.MAZE_DIR / "l_corner.toml").read_text()
ARC_MAZE = """name = "arcs"
channel_width = 0.045
wall_thickness = 0.01
wall_height = 0.04
origin = [0.50, -0.10]
heading = 0.0
arc_step = {step}
segments = [{{ line = 0.1 }}, {{ arc = 0.1, turn = 90.0 }}, {{ line = 0.1 }}]
"""
SWEEP = """instances = {instances}
chunk = 2
robot = "{robot}"
duration = {duration}
out = "{{out}}"
planner = "{planner}"
[params]
{params}
[grid]
{grid}
[world]
mazes = ["{maze}"]
lateral = {lateral}
"""
TUNE = """robot = "peg"
duration = 2.0
iterations = 1
out = "{{out}}"
[tune]
k_max = [300.0, 1500.0]
[train]
n_generated = 1
{train}
[heldout]
mazes = ["l_corner"]
"""


def sweep(instances=4, robot="peg", duration="2.0", planner="paper", params="", grid="",
          maze="l_corner", lateral="[-0.004, 0.004]") -> str:
  return SWEEP.format(instances=instances, robot=robot, duration=duration, planner=planner,
                      params=params, grid=grid, maze=maze, lateral=lateral)


# id, files {name: text or bytes}, argv (with {dir}), the message's field
CASES = [
    # --- inputs that ran and misled (exit 0 before)
    ("sweep_lateral_outside_channel", {"s.toml": sweep(lateral="[-0.05, 0.05]")},
     ["sweep", "{dir}/s.toml"], "world.lateral: l_corner: a start 0.05 m off"),
    ("sweep_lateral_outside_a_family_channel",
     {"s.toml": sweep(lateral="[-0.008, 0.008]").replace(
         "[world]\n", "[world]\nchannel_width = [0.035, 0.05]\n")},
     ["sweep", "{dir}/s.toml"], "world.lateral: l_corner: a start 0.008 m off"),
    ("tune_lateral_outside_channel", {"t.toml": TUNE.format(train="lateral = [0.0, 0.03]")},
     ["tune", "{dir}/t.toml"], "train.lateral"),
    ("maze_channel_narrower_than_peg",
     {"m.toml": L_CORNER.replace("channel_width = 0.045", "channel_width = 0.025")},
     ["run", "--robot", "peg", "--maze", "{dir}/m.toml"], "m.toml: channel_width: must be >="),
    ("validate_channel_narrower_than_peg",
     {"m.toml": L_CORNER.replace("channel_width = 0.045", "channel_width = 0.031")},
     ["validate", "{dir}/m.toml"], "channel_width"),
    ("maze_walls_lower_than_the_peg",
     {"m.toml": L_CORNER.replace("wall_height = 0.04", "wall_height = 0.003")},
     ["run", "--robot", "peg", "--maze", "{dir}/m.toml"], "m.toml: wall_height: must be >="),
    ("tune_generator_thin_walls",
     {"t.toml": TUNE.format(train="generator = { wall_thickness = 0.0005 }")},
     ["tune", "{dir}/t.toml"], "train.generator.wall_thickness: must be >= 0.002"),
    ("set_variant_under_paper", {}, ["run", "--robot", "peg", "--set", "variant=1"],
     "--set variant: is read by planner \"switch\" only"),
    ("grid_variant_under_paper", {"s.toml": sweep(grid="variant = [0.0, 1.0]")},
     ["sweep", "{dir}/s.toml"], "grid.variant: is read by planner \"switch\" only"),
    ("params_variant_under_robust", {"s.toml": sweep(planner="robust", params="variant = 1.0")},
     ["sweep", "{dir}/s.toml"], "params.variant"),
    ("set_reading_under_robust", {}, ["run", "--robot", "peg", "--planner", "robust", "--set",
                                      "reading=2"], "--set reading: a reading of"),
    ("set_k_null_on_the_peg", {}, ["run", "--robot", "peg", "--set", "k_null=9"],
     "--set k_null: the floating peg"),
    ("tune_k_rot_on_the_peg", {"t.toml": TUNE.format(train="").replace(
        "[tune]\n", "[tune]\nk_rot = [10.0, 50.0]\n")}, ["tune", "{dir}/t.toml"], "tune.k_rot"),
    ("tune_generator_negative_channel",
     {"t.toml": TUNE.format(train="generator = { channel_width = -0.01 }")},
     ["tune", "{dir}/t.toml"], "train.generator.channel_width: must be > 0"),
    ("tune_generator_channel_narrower_than_peg",
     {"t.toml": TUNE.format(train="generator = { channel_width = 0.02 }")},
     ["tune", "{dir}/t.toml"], "train.generator.channel_width: must be >= 0.032"),
    ("tune_generator_bad_type",
     {"t.toml": TUNE.format(train="generator = { n_segments = 4 }")},
     ["tune", "{dir}/t.toml"], "train.generator.n_segments: must be a range"),
    ("duration_negative", {}, ["run", "--robot", "peg", "--duration", "-5"], "--duration: must be > 0, got -5"),
    ("duration_zero", {}, ["run", "--robot", "peg", "--duration", "0"], "--duration: must be > 0, got 0"),
    ("duration_inf", {}, ["run", "--robot", "peg", "--duration", "inf"], "--duration: must be a number, got inf"),
    ("duration_nan", {}, ["run", "--robot", "peg", "--duration", "nan"], "--duration: must be a number, got nan"),
    ("sweep_duration_zero", {"s.toml": sweep(duration="0.0")}, ["sweep", "{dir}/s.toml"],
     "duration: must be > 0"),
    ("sweep_duration_inf", {"s.toml": sweep(duration="inf")}, ["sweep", "{dir}/s.toml"],
     "duration: must be a number"),
    ("params_file_bogus_profile", {"p.toml": 'profile = "bogus"\n'},
     ["run", "--robot", "peg", "--params", "{dir}/p.toml"], "p.toml: profile: unknown profile"),
    ("profile_flag_unknown", {}, ["run", "--profile", "bogus"], "--profile bogus"),
    # --- failures that left debris
    ("sweep_start_out_of_reach", {"m.toml": L_CORNER + "floor_z = 0.9\n",
                                  "s.toml": sweep(robot="panda", maze="{dir}/m.toml")},
     ["sweep", "{dir}/s.toml"], "s.toml: world: instance"),
    # --- tracebacks before
    ("maze_not_utf8", {"m.toml": b'name = "\xff\xfe"\n'}, ["validate", "{dir}/m.toml"],
     "m.toml: file: not UTF-8"),
    ("run_maze_not_utf8", {"m.toml": b'name = "\xff"\n'}, ["run", "--maze", "{dir}/m.toml"],
     "m.toml: file: not UTF-8"),
    ("sweep_config_not_utf8", {"s.toml": b"instances = 4 # \xe9\n"}, ["sweep", "{dir}/s.toml"],
     "s.toml: file: not UTF-8"),
    ("params_file_not_utf8", {"p.json": b'{"k_max": "\xff"}'},
     ["run", "--robot", "peg", "--params", "{dir}/p.json"], "p.json: file: not UTF-8"),
    ("maze_gen_abc", {}, ["run", "--maze", "gen:abc"], "--maze gen:abc: expected gen:<seed>"),
    ("maze_gen_negative", {}, ["run", "--maze", "gen:-5"], "--maze gen:-5"),
    ("sweep_maze_gen_negative", {"s.toml": sweep(maze="gen:-5")}, ["sweep", "{dir}/s.toml"],
     "world.mazes[0]: 'gen:-5'"),
    ("seed_negative", {}, ["run", "--seed", "-1"], "--seed: must be >= 0, got -1"),
    ("batch_zero", {}, ["run", "--batch", "0"], "--batch: must be >= 1, got 0"),
    ("noise_negative", {}, ["run", "--noise", "-0.1"], "--noise: must be >= 0, got -0.1"),
    ("params_file_with_other_tables", {"p.toml": "instances = 4\n[params]\nk_max = 900.0\n"},
     ["run", "--robot", "peg", "--params", "{dir}/p.toml"], "p.toml: instances: unknown key"),
    ("seed_not_int", {}, ["run", "--seed", "x"], "argument --seed: invalid int value"),
    ("set_inf", {}, ["run", "--set", "k_max=inf"], "--set k_max"),
    ("set_not_number", {}, ["run", "--set", "k_max=abc"], "--set k_max: 'abc' is not a number"),
    ("params_file_string_value", {"p.toml": 'k_max = "high"\n'},
     ["run", "--robot", "peg", "--params", "{dir}/p.toml"], "p.toml: k_max: must be a number"),
    ("params_json_string_value", {"p.json": '{"params": {"f_low": "5"}}'},
     ["run", "--robot", "peg", "--params", "{dir}/p.json"], "p.json: f_low: must be a number"),
    ("run_out_is_a_file", {"f.txt": "x"}, ["run", "--robot", "peg", "--out", "{dir}/f.txt"],
     "--out: "),
    ("run_out_under_a_file", {"f.txt": "x"},
     ["run", "--robot", "peg", "--out", "{dir}/f.txt/sub"], "f.txt is a file"),
    ("sweep_out_is_a_file", {"f.txt": "x", "s.toml": sweep()},
     ["sweep", "{dir}/s.toml", "--out", "{dir}/f.txt"], "--out: "),
    ("tune_out_is_a_file", {"f.txt": "x", "t.toml": TUNE.format(train="")},
     ["tune", "{dir}/t.toml", "--out", "{dir}/f.txt"], "--out: "),
    ("run_start_out_of_reach", {"m.toml": L_CORNER + "floor_z = 0.9\n"},
     ["run", "--robot", "panda", "--maze", "{dir}/m.toml"], "--maze"),
    # --- unbounded work
    ("tiny_arc_step", {"m.toml": ARC_MAZE.format(step=0.01)}, ["validate", "{dir}/m.toml"],
     "m.toml: arc_step: 0.01 deg makes"),
    ("too_many_screws", {"m.toml": L_CORNER + "[[clutter]]\nat = 0.1\n" * 40},
     ["validate", "{dir}/m.toml"], "m.toml: clutter: 40 screws, more than"),
    ("sweep_huge_instances", {"s.toml": sweep(instances=10**12)}, ["sweep", "{dir}/s.toml"],
     "instances: 1000000000000 instances need about"),
    ("run_huge_batch", {}, ["run", "--robot", "peg", "--batch", "100000000"],
     "--batch: 100000000"),
    ("tune_huge_starts", {"t.toml": TUNE.format(train="starts = 1000000000000")},
     ["tune", "{dir}/t.toml"], "train.starts"),
    ("sweep_seed_negative", {"s.toml": "seed = -1\n" + sweep()}, ["sweep", "{dir}/s.toml"],
     "seed: must be >= 0"),
    # --- issue 26: physical inputs with no upper bound, options larger than the scene
    ("run_duration_beyond_the_step_counter", {}, ["run", "--robot", "peg", "--duration", "1e9"],
     "--duration: must be <= 3600"),
    ("sweep_duration_beyond_an_hour", {"s.toml": sweep(duration="1e9")},
     ["sweep", "{dir}/s.toml"], "s.toml: duration: must be <= 3600"),
    ("sweep_heading_backwards", {"s.toml": sweep() + "heading = [-170.0, 170.0]\n"},
     ["sweep", "{dir}/s.toml"], "world.heading: must lie within [-45, 45]"),
    ("tune_heading_backwards", {"t.toml": TUNE.format(train="heading = [0.0, 120.0]")},
     ["tune", "{dir}/t.toml"], "train.heading: must lie within"),
    ("run_window_larger_than_the_scene", {}, ["run", "--robot", "peg", "--maze", "l_corner",
                                              "--window", "500"],
     "--window: 500 wall slots are more than the 8"),
    ("sweep_window_larger_than_the_scene", {"s.toml": "window = 64\n" + sweep()},
     ["sweep", "{dir}/s.toml"], "s.toml: window: 64 wall slots are more than the 8"),
    ("run_friction_beyond_any_polymer", {}, ["run", "--robot", "peg", "--friction", "50"],
     "--friction 50: must be <= 2"),
]


def _listing(folder: Path) -> dict[str, bytes]:
  return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else b"<dir>"
          for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("files, argv, field", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, monkeypatch, capsys, files,
                                                      argv, field):
  monkeypatch.chdir(tmp_path)  # default out folders (runs/<maze>) would land here
  from mjx_explorer.loop import runner
  from mjx_explorer.study import tune

  def no_compute(*args, **kwargs):
    raise AssertionError("bad input reached the simulation")
  monkeypatch.setattr(runner.Runner, "run", no_compute)
  monkeypatch.setattr(tune, "run", no_compute)
  for name, text in files.items():
    data = text if isinstance(text, bytes) else text.replace("{dir}", str(tmp_path)).replace(
        "{out}", str(tmp_path / "out")).encode()
    (tmp_path / name).write_bytes(data)
  before = _listing(tmp_path)
  argv = [a.replace("{dir}", str(tmp_path)) for a in argv]
  try:
    code = cli.main(argv)
  except SystemExit as exit:  # argparse
    code = exit.code
  err = capsys.readouterr().err
  assert code == 2, err
  assert err.count("\n") == 1 and err.endswith("\n"), err
  assert "Traceback" not in err and "error: " in err, err
  assert field.replace("{dir}", str(tmp_path)) in err, err
  assert _listing(tmp_path) == before


def test_every_flag_value_type_of_run_is_covered_by_a_case():
  """The battery names each class of the issue at least once (a guard against trimming)."""
  ids = " ".join(c[0] for c in CASES)
  for word in ("lateral", "channel", "variant", "reading", "generator", "duration", "profile",
               "out_of_reach", "not_utf8", "gen_abc", "seed", "string_value", "out_is_a_file",
               "arc_step", "huge"):
    assert word in ids, word


# ------------------------------------------------------------------ end to end


def test_end_to_end_one_line_and_no_warp_lines(tmp_path):
  bad = tmp_path / "bad.toml"
  bad.write_bytes(b'name = "\xff"\n')
  for argv in (["run", "--maze", "gen:abc", "--out", str(tmp_path / "o")],
               ["validate", str(bad)]):
    out = subprocess.run([sys.executable, "-m", "mjx_explorer.cli", *argv], capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr, out.stderr
    assert "Failed to import" not in out.stdout + out.stderr
  assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_warp_lines_are_dropped_and_nothing_else():
  from mjx_explorer import warp_quiet
  text = ("Failed to import warp: No module named 'warp'\nkeep me\n"
          "Failed to import mujoco_warp: No module named 'warp'\nFailed to import x\n")
  assert warp_quiet.drop_warp_lines(text) == "keep me\nFailed to import x\n"
  code = ("import mjx_explorer, importlib.util, mujoco.mjx; "
          "print('warp' if importlib.util.find_spec('warp') else 'absent')")
  out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
  if out.stdout.strip() == "absent":
    assert out.stdout == "absent\n", out.stdout
  plain = subprocess.run([sys.executable, "-c", "import mujoco.mjx"], capture_output=True,
                         text=True, timeout=120)
  if out.stdout.strip() == "absent":  # without mjx_explorer first, MuJoCo still prints them
    assert "Failed to import warp" in plain.stdout


# ------------------------------------------------------------------ output a user can read


def test_run_table_names_the_abort_with_units_and_a_legend():
  from mjx_explorer.viz import table
  m = {"outcome": "error", "ct": math.nan, "ed": 0.5, "f_avg": 7.0, "f_avg_true": 6.0,
       "f_peak": 61.0, "dx_max": 0.01, "n_bounces": 2, "t_bounce": 1.5}
  text = table.run_table([("high", m, 60.0), ("low", {**m, "outcome": "success", "ct": 30.0},
                                              45.0)])
  head, _, high, low, legend = text.splitlines()
  assert high.split(" | ")[1] == "abort (60 N)" and low.split(" | ")[1] == "success"
  assert high.split(" | ")[2] == "-"
  for cell in head.split(" | ")[1:]:
    assert cell == "outcome" or cell.endswith(")"), cell  # a unit on every number column
  assert legend.startswith("legend: ") and "f_abort" in legend


def test_strict_json_writes_null_for_nan():
  from mjx_explorer.study import summary
  data = {"a": math.nan, "b": [1.0, math.inf], "c": {"d": -math.inf, "e": "x"}}
  text = json.dumps(summary.jsonable(data), allow_nan=False)
  assert json.loads(text) == {"a": None, "b": [1.0, None], "c": {"d": None, "e": "x"}}


def test_limits_peg_is_the_robots_peg():
  from mjx_explorer.world import robot
  assert limits.PEG_DIAMETER == pytest.approx(2 * robot.PEG_RADIUS)
  for name in maze_lib.shipped_names():  # every shipped maze passes the limits
    assert limits.channel_problem(maze_lib.load_shipped(name).channel_width) is None
    assert limits.start_problem(maze_lib.load_shipped(name).channel_width, (-0.008, 0.008)) \
        is None


def test_help_lists_fields_defaults_and_examples(capsys):
  for command in ("sweep", "tune"):
    with pytest.raises(SystemExit):
      cli.main([command, "--help"])
    out = capsys.readouterr().out
    assert "examples/" in out and "duration: number > 0 (default" in out, out
  with pytest.raises(SystemExit):
    cli.main(["run", "--help"])
  out = " ".join(capsys.readouterr().out.split())
  assert "k_max, k_min" in out and "at least 30 s" in out


def test_memory_estimate_uses_the_available_memory(monkeypatch):
  monkeypatch.setattr(user_input, "available_memory", lambda: 8 * 2**30)
  user_input.check_memory(1000, 4096, "x", "instances", "instances")
  with pytest.raises(user_input.UserError, match="x: instances: 2000000 instances need"):
    user_input.check_memory(2_000_000, 4096, "x", "instances", "instances")
