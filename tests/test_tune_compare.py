"""Issue 28's comparison harness (study/tune_compare.py) without rollouts: one budget gives
each method its iterations, seeds shift the training mazes only, and the tables computed from
synthetic raw rows equal the numbers put in (paired differences, Wilson intervals, biases)."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import one_line
from mjx_explorer.study import estimators as est
from mjx_explorer.study import tune
from mjx_explorer.study import tune_compare as tc

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("k_max", "k_min", "f_low", "f_high")


@pytest.fixture(scope="module")
def base():
  return tune.load_config(ROOT / "examples" / "tune_compare_cpu.toml")


def test_one_budget_gives_each_method_its_iterations(base):
  its = {m: tc.method_config(base, m, 0, 12).iterations for m in tc.METHODS}
  assert its == {"grad": 6, "zeroth": 3, "blend": 2, "es": 3, "es_cma": 3}
  for m in tc.METHODS:  # the budget spent never exceeds the budget
    c = tc.method_config(base, m, 0, 12)
    assert c.iterations * tune.episodes_per_iteration(c, 1) <= 12
  c = tc.method_config(base, "es_cma", 2, 12)
  assert (c.estimator, c.es_strategy, c.seed, c.train.seed) == ("es", "cma_es", 2, base.train.seed + 2)
  assert c.heldout == base.heldout


def test_a_seed_whose_training_mazes_are_the_heldout_ones_is_refused(base):
  bad = dataclasses.replace(base, train=dataclasses.replace(base.train, seed=base.heldout.seed - 1,
                                                            generator=base.heldout.generator))
  with pytest.raises(ValueError, match="held-out"):
    tc.method_config(bad, "grad", 1, 12)


def _held(method, seed, values, success):
  return [{"method": method, "seed": str(seed), "instance": f"gen:{i}#0", "objective": str(v),
           "success": str(s), "f_avg": "1", "ct": "1", "ed": "0", "wall_s": "10",
           **{k: "1" for k in NAMES}} for i, (v, s) in enumerate(zip(values, success))]


def _runs(method, seeds, iterations, episodes, steps=8000):
  return [{"method": method, "seed": str(s), "iteration": str(i), "episodes": str(episodes * (i + 1)),
           "steps": str(steps), "wall_s": "2.0"} for s in seeds for i in range(iterations)]


def test_compare_table_pairs_each_instance_with_the_papers_value():
  paper = [10.0, 12.0, 30.0, 11.0]
  held = _held("paper", -1, paper, [1, 1, 0, 1])
  for s in range(3):  # every seed 1.5 below the paper on every instance, one failure fixed
    held += _held("zeroth", s, [v - 1.5 for v in paper], [1, 1, 1, 1])
  table = tc.compare_table(_runs("zeroth", range(3), 3, 8), held)
  row = next(line for line in table.splitlines() if line.startswith("| zeroth |"))
  cells = [c.strip() for c in row.split("|")[1:-1]]
  assert cells[1] == "3" and cells[2] == "3" and cells[3] == "24 x 8000"
  assert cells[7] == "-1.500 [-1.500, -1.500]"
  assert cells[6].startswith(f"{np.mean(paper) - 1.5:.3f} [")
  lo, hi = tc.stats.wilson(12, 12)
  assert cells[8] == f"12/12 [{lo:.2f}, {hi:.2f}]"
  assert "| paper's values |" in table and "3/4" in table


def test_bootstrap_interval_covers_the_mean_and_is_deterministic():
  rng = np.random.default_rng(0)
  t = rng.normal(2.0, 1.0, size=(3, 40))
  lo, hi = tc.bootstrap_mean(t)
  assert lo < t.mean() < hi and (lo, hi) == tc.bootstrap_mean(t)
  assert hi - lo < 1.0


def _quality_rows(g1, g0):
  rows = []
  for i, g in enumerate(g1):
    rows.append({"point": "p", "kind": "pathwise", "pair": "-1", "instance": str(i),
                 "j_plus": "1", "j_minus": "nan", "cut_steps": "0",
                 **{f"grad_{k}": str(x) for k, x in zip(NAMES, g)}})
  for k_pair in range(g0.shape[0]):
    for i in range(g0.shape[1]):
      rows.append({"point": "p", "kind": "zeroth", "pair": str(k_pair), "instance": str(i),
                   "j_plus": "1", "j_minus": "0", "cut_steps": "0",
                   **{f"grad_{k}": str(x) for k, x in zip(NAMES, g0[k_pair, i])}})
  return rows


def test_quality_rows_measure_the_bias_of_the_pathwise_gradient():
  rng = np.random.default_rng(5)
  g0 = rng.normal([1.0, -2.0, 0.5, 3.0], 1.0, size=(8, 4, 4))
  g1 = np.tile([1.0, 0.0, 0.5, 3.0], (4, 1))  # biased by +2 in k_min only
  q = tc.quality_rows(_quality_rows(g1, g0), NAMES, pairs=2, gammas=(1.0, 1e6))
  ref = g0.reshape(-1, 4).mean(axis=0)
  for a, row in enumerate(q):
    assert row["ref"] == pytest.approx(ref[a])
    assert row["grad_bias"] == pytest.approx(g1[0, a] - ref[a])
    assert row["grad_se"] == 0.0
    assert row["zeroth_se"] == pytest.approx(g0.reshape(-1, 4)[:, a].std(ddof=1) / np.sqrt(8))
    assert row["alpha_1e+06"] == 1.0  # a huge tolerated bias: the zero-variance pathwise one
    assert row["blend_bias_1e+06"] == pytest.approx(np.mean(
        [g1[0, a] - np.delete(g0, [2 * g, 2 * g + 1], axis=0).reshape(-1, 4)[:, a].mean()
         for g in range(4)]))
  table = tc.quality_table(_quality_rows(g1, g0), NAMES, 2, (1.0,))
  assert table.count("\n") == 1 + 4 and "| p | k_min |" in table


def test_tuning_md_holds_the_comparison_tables_as_their_data_give():
  """docs/TUNING.md's issue-28 tables re-render from the committed raw data (doc_tables
  kinds tune-compare and tune-gradient-quality), inside the issue's own markers."""
  from mjx_explorer.study import doc_tables
  metas = {m["kind"]: m for m in doc_tables.metas(ROOT, "docs/TUNING.md")}
  assert {"tune-compare", "tune-gradient-quality"} <= set(metas)
  text = (ROOT / "docs" / "TUNING.md").read_text(encoding="utf-8")
  mine = text[text.index("<!-- issue28:estimators -->"):text.index("<!-- /issue28:estimators -->")]
  for kind in ("tune-compare", "tune-gradient-quality"):
    written = doc_tables.read_written(metas[kind], ROOT)
    assert written is not None and written in mine
    assert written == doc_tables.render(metas[kind], ROOT)


@pytest.mark.parametrize("argv, flag", [
    (["run", "examples/tune_compare_cpu.toml", "--methods", "bogus", "--out", "x"], "--methods"),
    (["run", "examples/tune_compare_cpu.toml"], "--out"),
    (["render", "no/such/folder"], "meta.json"),
    (["heldout", "examples/tune_compare_cpu.toml", "--out", "no/such/folder"], "meta.json"),
])
def test_the_command_line_refuses_bad_input_in_one_line(argv, flag, capsys):
  from mjx_explorer.study import tune_compare_run
  one_line.assert_one_line(tune_compare_run.main, argv, flag, capsys)


def test_render_prints_the_tables_of_the_committed_comparison(capsys):
  from mjx_explorer.study import table_inputs
  from mjx_explorer.study import tune_compare_run
  root = Path(__file__).resolve().parents[1] / "docs" / "tuning" / "compare_cpu"
  assert tune_compare_run.main(["render", str(root)]) == 0
  out = capsys.readouterr().out
  runs = table_inputs.read_csv(root / "runs.csv.gz")
  held = table_inputs.read_csv(root / "heldout.csv.gz")
  assert tc.compare_table(runs, held) in out and "| paper's values |" in out


def test_a_compare_runs_report_says_it_was_not_evaluated_instead_of_a_table_of_nan(base):
  nan = {"objective": np.nan, "success": np.nan, "f_avg": np.nan, "ct_success": np.nan,
         "ed": np.nan, "n": 4, "n_nonfinite": 0}
  ok = dict(nan, objective=12.5, success=1.0, f_avg=2.0, ct_success=5.0, ed=0.2)
  p = {k: 1.0 for k in NAMES}
  assert tc._NoEvaluation.evaluates is False and tune.Tuner.evaluates is True

  def result(summary, evaluated):
    ev = {s: {"initial": summary, "tuned": summary} for s in ("heldout", "train")}
    return tune.TuneResult([], p, p, ev, 0, 1.0, evaluated)

  skipped = tune.report(base, result(nan, False))
  assert "Not evaluated in this run" in skipped and "| held-out |" not in skipped
  assert "nan" not in skipped.lower()
  done = tune.report(base, result(ok, True))
  assert "Evaluated with the exact planner:" in done and "| held-out | tuned | 4 | 12.500 |" in done


def test_a_run_with_no_method_and_no_quality_writes_its_meta_and_stops(tmp_path, capsys):
  """``run --methods`` (none; gpu_jobs.sh tune_quality with --quality-pairs 0): the wall slots
  come from the blend's configs of the seeds, nothing is tuned, the meta is written."""
  import json
  from mjx_explorer.study import tune_compare_run
  out = tmp_path / "q"
  assert tune_compare_run.main(["run", "examples/tune_compare_cpu.toml", "--methods",
                                "--seeds", "1", "--n-train", "2", "--quality-pairs", "0",
                                "--out", str(out)]) == 0
  meta = json.loads((out / "meta.json").read_text())
  assert meta["methods"] == [] and meta["seeds"] == [1]
  assert not (out / "runs.csv.gz").exists() and not (out / "quality.csv.gz").exists()
  assert meta["quality_points"] == list(tc.POINTS)
  one_line.assert_one_line(tune_compare_run.main, ["heldout", "examples/tune_compare_cpu.toml",
                                                   "--out", str(out)], "methods", capsys)


def test_quality_points_draw_what_the_run_of_all_points_draws(base, monkeypatch):
  """``run --points``: a point's zeroth-order directions take their key from its place in
  POINTS, not from its place among the points asked for."""
  keys = []

  class Tuner:
    def __init__(self, *_):
      pass

    def pathwise(self, u):
      return np.zeros(1), np.zeros((1, 4)), {"cut_steps": np.zeros(1)}

    def zeroth_samples(self, u, key):
      keys.append(key)
      return np.zeros((1, 4)), np.zeros(2), None

  monkeypatch.setattr(tc.tune, "Tuner", Tuner)
  monkeypatch.setattr(tc, "write_csv", lambda *a: None)
  last = list(tc.POINTS)[-1]
  tc.quality(base, {last: tc.POINTS[last]}, 1, Path("x"), log=lambda *_: None)
  tc.quality(base, dict(tc.POINTS), 1, Path("x"), log=lambda *_: None)
  assert keys == [1000 + len(tc.POINTS) - 1, *range(1000, 1000 + len(tc.POINTS))]
