"""Tests of sweeps (mjx_explorer.study.sweep): results, resume, one program, config errors, replay.

CPU, floating peg, the short l_corner maze, 5 s episodes: every sweep of this file shares one
compiled program (``runner.runner_for`` caches it per process), so the file compiles twice:
the sweep and the traced replay.
"""

import dataclasses
import json
from pathlib import Path

import pytest

from mjx_explorer import cli
from mjx_explorer import user_input
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.study import summary as summary_lib
from mjx_explorer.study import configs
from mjx_explorer.study import sweep

# One xdist worker runs this module: its module-scoped fixture is built once (README).
pytestmark = pytest.mark.xdist_group(__name__)

# 10 instances in chunks of 4: three chunks, the last padded from 2 to 4 lanes.
BASE = """\
name = "t"
seed = 3
instances = 10
chunk = 4
robot = "peg"
duration = 5.0
out = "{out}"

[params]
profile = "self-tuning"

[grid]
f_high = [7.0, 9.0]

[random]
k_max = [600.0, 1200.0]

[world]
mazes = ["l_corner"]
lateral = [-0.008, 0.008]
heading = [-6.0, 6.0]
friction = [0.3, 0.6]
"""


def _write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
  folder.mkdir(parents=True, exist_ok=True)
  path = folder / name
  path.write_text(text.format(out=folder / "out"))
  return path


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
  """One uninterrupted sweep (through the API, so that its SweepResult is at hand)."""
  folder = tmp_path_factory.mktemp("ref")
  path = _write(folder, BASE)
  config = configs.load_sweep(path)
  result = sweep.run(config, folder / "out", quiet=True)
  return path, config, result


def _lines(path: Path) -> list[str]:
  return path.read_text().splitlines(keepends=True)


# ------------------------------------------------------------------------ (1) results


def test_sweep_writes_results_and_summary(ref):
  path, config, result = ref
  out = result.out
  assert result.complete and result.ran_chunks == (0, 1, 2) and result.skipped_chunks == ()
  lines = _lines(out / "results.csv")
  assert lines[0].rstrip("\n").split(",") == list(results_lib.columns())
  rows = results_lib.read_results(out / "results.csv", config)[0].rows()
  assert [int(r["index"]) for r in rows] == list(range(10))
  assert len(lines) == 11
  assert [int(r["chunk"]) for r in rows] == [0] * 4 + [1] * 4 + [2] * 2
  assert {r["f_high"] for r in rows} == {"7.0", "9.0"}
  assert all(r["outcome"] in ("success", "error", "timeout") for r in rows)
  assert all(0.3 <= float(r["friction"]) <= 0.6 for r in rows)
  for r in rows:  # the row's metrics are the rollout's: a timeout lasts the whole episode
    assert r["success"] == str(r["outcome"] == "success")
    if r["outcome"] == "timeout":
      assert float(r["duration"]) == pytest.approx(5.0) and r["ct"] == "nan"
  s = json.loads((out / "summary.json").read_text())
  o = s["overall"]
  assert o["n"] == 10 and o["success"] + o["errors"] + o["timeouts"] == 10
  assert o["success"] == sum(r["outcome"] == "success" for r in rows)
  assert [g["n"] for g in s["marginals"]["f_high"]] == [5, 5]
  assert len(s["failures"]) == 10 - o["success"]
  md = (out / "summary.md").read_text()
  assert "Wilson 95 %" in md and "## by f_high" in md and "## by maze" in md
  if s["failures"]:
    assert f"mjx-explorer run --replay {out / 'results.csv'}:" in md
  man = json.loads((out / "sweep.json").read_text())
  assert man["config_hash"] == config.hash and man["config"] == config.to_dict()
  assert man["scene"] == {"robot": "peg", "n_walls": 8, "n_clutter": 0}
  assert man["devices"] == {"backend": "cpu", "count": 1}


def test_instances_do_not_depend_on_chunking(ref):
  _, config, _ = ref
  a = sweep.plan(config)
  b = sweep.plan(configs.parse_sweep({**config.to_dict(), "chunk": 3}, "x.toml"))
  assert [(p.instance, p.params, p.cell) for p in a] == [(p.instance, p.params, p.cell) for p in b]
  assert [p.chunk for p in b][:4] == [0, 0, 0, 1]
  assert len({p.instance.seed for p in a}) == 10 and len({p.instance.lateral for p in a}) == 10
  c = sweep.plan(configs.parse_sweep({**config.to_dict(), "seed": 4}, "x.toml"))
  assert a[0].instance != c[0].instance


def test_generated_mazes_are_concrete_and_seeded(ref):
  _, config, _ = ref
  data = {**config.to_dict(), "world": {**config.to_dict()["world"],
                                        "mazes": ["l_corner", "gen:*"]}}
  first = sweep.plan(configs.parse_sweep(data, "x.toml"))
  again = sweep.plan(configs.parse_sweep(data, "x.toml"))
  gens = [p.instance.maze for p in first if p.cell % 2 == 1]
  assert len(gens) == 5 and all(m.startswith("gen:") and m[4:].isdigit() for m in gens)
  assert len(set(gens)) == 5 and gens == [p.instance.maze for p in again if p.cell % 2 == 1]
  assert all(p.instance.maze == "l_corner" for p in first if p.cell % 2 == 0)


def test_summary_statistics():
  config = configs.parse_sweep(
      {"instances": 4, "grid": {"f_high": [7.0, 9.0]}, "world": {"mazes": ["l_corner"]}}, "s.toml")
  rows = [{"index": str(i), "cell": str(i % 2), "maze": "l_corner", "outcome": o, "ct": ct,
           "ed": "0.4", "f_avg": fa, "f_high": ("7.0", "9.0")[i % 2]}
          for i, (o, ct, fa) in enumerate([("success", "10.0", "2.0"), ("error", "nan", "6.0"),
                                           ("success", "12.0", "4.0"), ("timeout", "nan", "0.0")])]
  s = summary_lib.summarize(config, rows, "r/results.csv")
  o = s["overall"]
  assert (o["n"], o["success"], o["errors"], o["timeouts"]) == (4, 2, 1, 1)
  assert o["ci95"][0] == pytest.approx(0.15, abs=0.01) and o["ci95"][1] == pytest.approx(0.85,
                                                                                         abs=0.01)
  assert s["distributions"]["ct"] == {"n": 2, "mean": 11.0, "median": 11.0,
                                      "p10": pytest.approx(10.2), "p90": pytest.approx(11.8)}
  seven, nine = s["marginals"]["f_high"]
  assert (seven["value"], seven["n"], seven["success"], seven["ct_mean"]) == (7.0, 2, 2, 11.0)
  assert (nine["success"], nine["errors"], nine["timeouts"], nine["f_avg_mean"]) == (0, 1, 1, 3.0)
  assert [f["index"] for f in s["failures"]] == [1, 3]
  assert s["failures"][0]["params"] == {"f_high": 9.0}
  assert s["replay"] == "mjx-explorer run --replay r/results.csv:1"
  assert "| 9 | 2 | 0/2 = 0.00" in summary_lib.summary_markdown(s)


# ------------------------------------------------------------------- (2) interrupt, resume


def test_interrupt_and_resume_equals_one_run(ref, tmp_path, capsys):
  path, config, result = ref
  want = (result.out / "results.csv").read_text()
  out = tmp_path / "out"
  stopped = sweep.run(config, out, max_chunks=1)
  assert not stopped.complete and stopped.ran_chunks == (0,)
  csv_path = out / "results.csv"
  assert csv_path.read_text() == "".join(want.splitlines(keepends=True)[:5])
  assert not (out / "summary.json").exists()
  # A crash while writing chunk 1: one complete row of it and a truncated one.
  ref_lines = want.splitlines(keepends=True)
  with open(csv_path, "a") as f:
    f.write(ref_lines[5] + ref_lines[6][:25])
  assert cli.main(["sweep", str(path), "--out", str(out), "--quiet"]) == 0
  got = csv_path.read_text()
  assert got == want
  indices = [line.split(",")[0] for line in got.splitlines()[1:]]
  assert len(indices) == len(set(indices)) == 10
  # Nothing is run again once complete, and the file stays as it is.
  again = sweep.run(config, out)
  assert again.complete and again.ran_chunks == () and again.skipped_chunks == (0, 1, 2)
  assert csv_path.read_text() == want
  s_ref = json.loads((result.out / "summary.json").read_text())
  s_new = json.loads((out / "summary.json").read_text())
  assert s_new["overall"] == s_ref["overall"] and s_new["marginals"] == s_ref["marginals"]
  # A different config in the same folder is an error, and changes nothing.
  other = _write(tmp_path / "other", BASE.replace("seed = 3", "seed = 4"))
  capsys.readouterr()
  assert cli.main(["sweep", str(other), "--out", str(out), "--quiet"]) == 2
  err = capsys.readouterr().err
  assert err.count("\n") == 1 and "sweep.json: config_hash: the folder holds a different" in err
  assert csv_path.read_text() == want


def test_truncated_header_is_repaired(ref, tmp_path):
  _, config, result = ref
  out = tmp_path / "out"
  sweep.run(config, out, max_chunks=0)
  (out / "results.csv").write_text("index,chunk,ce")
  results, repaired = results_lib.read_results(out / "results.csv", config)
  assert repaired and results.lines == {}
  (out / "results.csv").write_text("index,1,2\n")
  with pytest.raises(user_input.UserError, match="header"):
    results_lib.read_results(out / "results.csv", config)


# ---------------------------------------------------------------------- (3) one program


def test_one_compiled_program_serves_every_chunk(ref):
  _, config, result = ref
  assert config.n_chunks == 3 and config.instances % config.chunk != 0  # a padded last chunk
  assert result.programs == 1
  scene = sweep.scene_config(config, sweep.plan(config))
  runner = runner_lib.runner_for(rollout_lib.RolloutConfig(scene=scene, duration=config.duration))
  assert runner.programs == 1  # still one after every sweep of this file so far


# -------------------------------------------------------------------- (4) config errors


BAD = [
    ("unknown_param", ("[params]\n", "[params]\nbogus = 1.0\n"), "params.bogus: unknown parameter"),
    ("unknown_grid_param", ("f_high = [7.0, 9.0]", "fhigh = [7.0, 9.0]"), "grid.fhigh: unknown"),
    ("unknown_random_param", ("k_max = [600.0, 1200.0]", "kmax = [1.0, 2.0]"), "random.kmax"),
    ("empty_range", ("k_max = [600.0, 1200.0]", "k_max = []"), "random.k_max: must be a range"),
    ("reversed_range", ("k_max = [600.0, 1200.0]", "k_max = [1200.0, 600.0]"),
     "random.k_max: empty range"),
    ("empty_grid", ("f_high = [7.0, 9.0]", "f_high = []"), "grid.f_high: must be a non-empty"),
    ("chunk_0", ("chunk = 4", "chunk = 0"), "chunk: must be >= 1, got 0"),
    ("instances_0", ("instances = 10", "instances = 0"), "instances: must be >= 1, got 0"),
    ("unknown_maze", ('"l_corner"]', '"l_corner", "no_such_maze"]'),
     "world.mazes[1]: no_such_maze: name: unknown maze"),
    ("bad_gen", ('"l_corner"]', '"gen:abc"]'), "world.mazes[0]: 'gen:abc'"),
    ("f_low_above_f_high", ("f_high = [7.0, 9.0]", "f_low = [5.0, 8.0]"),
     "grid.f_low: instance 1 (cell 1): f_low: 8 >= f_high 7"),
    ("f_high_below_f_low", ("f_high = [7.0, 9.0]", "f_high = [7.0, 4.0]"),
     "grid.f_high: instance 1 (cell 1): f_low: 5 >= f_high 4"),
    ("unknown_top_key", ("robot = ", "colour = 1\nrobot = "), "colour: unknown key"),
    ("unknown_world_key", ("[world]\n", "[world]\nwind = 1\n"), "world.wind: unknown key"),
    ("bad_robot", ('robot = "peg"', 'robot = "ur5"'), "robot: must be one of"),
    ("bad_friction", ("friction = [0.3, 0.6]", "friction = [0.0, 0.6]"), "world.friction"),
    ("solref_timeconst_below_2_steps", ("friction = [0.3, 0.6]",
                                        "solref_timeconst = [0.001, 0.02]"),
     "world.solref_timeconst: must be >= 2 timesteps"),
    ("bad_solref_dampratio", ("friction = [0.3, 0.6]", "solref_dampratio = [0.0, 1.0]"),
     "world.solref_dampratio: must be > 0"),
    ("bad_reading", ("f_high = [7.0, 9.0]", "reading = [0.0, 4.0]"),
     "grid.reading: instance 1 (cell 1): reading: must be 0"),
    ("reading_with_robust", ('duration = 5.0\nout = "{out}"\n\n[params]\n',
                             'planner = "robust"\nduration = 5.0\nout = "{out}"\n\n[params]\n'
                             'reading = 1.0\n'), "params.reading: a reading of"),
]


@pytest.mark.parametrize("old_new, message", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_malformed_config_is_one_line_and_writes_nothing(tmp_path, capsys, old_new, message):
  old, new = old_new
  assert old in BASE
  path = _write(tmp_path, BASE.replace(old, new, 1))
  assert cli.main(["sweep", str(path), "--quiet"]) == 2
  err = capsys.readouterr().err
  assert err.count("\n") == 1 and err.startswith(f"mjx-explorer: error: {path}: "), err
  assert message in err, err
  assert not (tmp_path / "out").exists()


def test_contact_ranges_are_drawn_after_the_others(tmp_path):
  """solref ranges fill their columns and leave every other draw as it was without them."""
  base = sweep.plan(configs.load_sweep(_write(tmp_path / "a", BASE)))
  text = BASE + "solref_timeconst = [0.005, 0.05]\nsolref_dampratio = [0.5, 1.5]\n"
  contact = sweep.plan(configs.load_sweep(_write(tmp_path / "b", text)))
  for a, b in zip(base, contact):
    assert a.params == b.params
    ia, ib = a.instance, b.instance
    assert (ia.maze, ia.lateral, ia.heading, ia.friction, ia.seed) == (
        ib.maze, ib.lateral, ib.heading, ib.friction, ib.seed)
    assert ia.solref_timeconst is None and ia.solref_dampratio is None
    assert 0.005 <= ib.solref_timeconst <= 0.05 and 0.5 <= ib.solref_dampratio <= 1.5
  assert len({p.instance.solref_timeconst for p in contact}) == len(contact)


def test_valid_base_config_passes_validation(tmp_path):
  config = configs.load_sweep(_write(tmp_path, BASE))  # the base of the cases above is valid
  assert len(sweep.plan(config)) == 10 and config.n_cells == 2


# --------------------------------------------------------------------------- (5) replay


def test_replay_reproduces_the_row(ref, tmp_path, capsys):
  _, config, result = ref
  csv_path = result.out / "results.csv"
  rows = results_lib.read_results(csv_path, config)[0].rows()
  row = max(rows, key=lambda r: float(r["f_peak"]))  # the one with the most contact
  assert float(row["f_peak"]) > 1.0
  out = tmp_path / "replay"
  rc = cli.main(["run", "--replay", f"{csv_path}:{row['index']}", "--out", str(out), "--quiet"])
  assert rc == 0
  got = json.loads((out / "metrics.json").read_text())
  assert got["metrics"] == {k: row[k] for k in results_lib.metric_columns()}
  assert got["identical"] and got["differences"] == {}
  assert got["lanes"] == config.chunk  # the sweep's batch width: the same program's floats
  assert got["instance"]["maze"] == row["maze"] and got["instance"]["seed"] == int(row["seed"])
  assert (out / "trajectory.png").stat().st_size > 0
  assert "note:" not in capsys.readouterr().err  # the same devices as the sweep
  man_path = result.out / "sweep.json"
  man = json.loads(man_path.read_text())
  try:  # a sweep started on 2 GPUs: the replay says so and still runs
    man_path.write_text(json.dumps(dict(man, devices={"backend": "gpu", "count": 2})))
    assert cli.main(["run", "--replay", f"{csv_path}:{row['index']}", "--out", str(out),
                     "--quiet", "--no-plot"]) == 0
    assert "note: the sweep started on 2 gpu device(s)" in capsys.readouterr().err
  finally:
    man_path.write_text(json.dumps(man, indent=1) + "\n")
  assert cli.main(["run", "--replay", f"{csv_path}:99", "--out", str(out)]) == 2
  assert "index 99 not in" in capsys.readouterr().err


# ------------------------------------------------------------ (5) sweeps side by side


def test_sweeps_run_together_write_what_their_own_runs_write(ref, tmp_path):
  """``sweep.run_together`` (the equivalence studies' probes as one GPU batch): two sweeps of
  chunk 2 side by side, so each call has the 4 lanes of the reference's program. Sweep ``a``
  is the reference's config re-chunked: its rows are the reference's, the chunk column
  aside. Sweep ``b`` moves every start by 1 um. Each folder is an ordinary sweep folder that
  ``run`` finds complete; sweeps that differ in their rollout are refused."""
  _, config, result = ref
  a = configs.parse_sweep({**config.to_dict(), "chunk": 2}, "a.toml")
  lo, hi = a.lateral
  b = dataclasses.replace(a, lateral=(lo + 1e-6, hi + 1e-6))
  outs = {"a": tmp_path / "a", "b": tmp_path / "b"}
  # Sweep a was interrupted after its chunk 0 (the reference's rows 0-1): it resumes.
  sweep.run(a, outs["a"], max_chunks=0)
  ref_lines = _lines(result.out / "results.csv")
  (outs["a"] / "results.csv").write_text("".join(ref_lines[:3]))
  got = sweep.run_together({"a": a, "b": b}, outs)
  assert got["a"].complete and got["b"].complete and got["b"].ran_chunks == (0, 1, 2, 3, 4)
  assert got["a"].ran_chunks == (1, 2, 3, 4) and got["a"].skipped_chunks == (0,)
  assert got["a"].programs == 1

  def rows(out, cfg):
    return results_lib.read_results(out / "results.csv", cfg)[0].rows()

  want, ra, rb = rows(result.out, config), rows(outs["a"], a), rows(outs["b"], b)
  drop = lambda r: {k: v for k, v in r.items() if k != "chunk"}  # noqa: E731
  assert [drop(r) for r in ra] == [drop(r) for r in want]
  assert [float(y["lateral"]) - float(x["lateral"]) for x, y in zip(ra, rb)] == pytest.approx(
      [1e-6] * 10, abs=1e-9)
  assert sweep.run(b, outs["b"]).ran_chunks == ()
  assert json.loads((outs["b"] / "summary.json").read_text())["overall"]["n"] == 10
  with pytest.raises(ValueError, match="c: duration differs from a's"):
    sweep.run_together({"a": a, "c": dataclasses.replace(a, duration=4.0)},
                       {"a": tmp_path / "x", "c": tmp_path / "y"})
