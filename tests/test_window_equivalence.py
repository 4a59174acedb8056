"""The equivalence sweep's verdict (study/equivalence.py; scripts/window_equivalence.py and
backend_equivalence.py are its entry points) on hand-made tables: the window is held to the
full scene's own 1 um sensitivity, and overflows always fail."""

import pathlib

import numpy as np
import pytest

import one_line
from mjx_explorer.study import configs, sweep
from mjx_explorer.study import equivalence as weq

SEED27 = str(pathlib.Path(__file__).parents[1] / "examples"
             / "backend_equivalence_panda_elliptic_seed27_gpu.toml")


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


def _routes_cmp(window_ct, plus_ct, minus_ct):
  """20 robust instances, all successes: CT per run (the full scene's 20 s each)."""
  n = len(window_ct)
  ok = ["success"] * n
  return weq.compare({"full": _table(ok, [20.0] * n), "window": _table(ok, window_ct),
                      "shift+": _table(ok, plus_ct), "shift-": _table(ok, minus_ct)})


def test_route_aware_criterion_counts_route_flips_instead_of_the_maximum():
  base = [20.0] * 20
  flip = lambda x, where: [x if i in where else 20.0 for i in range(20)]  # noqa: E731
  # Each shift flips two routes by 28 s; the window one by 30 s: its maximum exceeds both
  # shifts' (the committed criterion fails), its flips are fewer (the route-aware one passes).
  cmp = _routes_cmp(flip(50.0, {3}), flip(48.0, {1, 7}), flip(48.0, {2, 9}))
  assert not weq.passed(cmp) and weq.passed_routes(cmp)
  assert cmp["route_changes"] == {"window": 1, "shift+": 2, "shift-": 2}
  # Three flips against the shifts' two: fails, though no flip is larger than theirs.
  cmp = _routes_cmp(flip(45.0, {3, 4, 5}), flip(48.0, {1, 7}), flip(48.0, {2, 9}))
  assert not weq.passed_routes(cmp)
  # A drift under the route threshold on every instance moves p50 beyond the shifts': fails.
  cmp = _routes_cmp([20.5] * 20, flip(48.0, {1}), flip(48.0, {2}))
  assert cmp["route_changes"]["window"] == 0 and not weq.passed_routes(cmp)
  assert weq.passed_routes(_routes_cmp(base, base, base))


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


def test_bad_chunk_is_one_line_and_writes_nothing(tmp_path, capsys):
  out = tmp_path / "beq"
  one_line.assert_one_line(weq.backend_main, [SEED27, "--chunk", "0", "--out", str(out)],
                           "--chunk", capsys)
  assert not out.exists()


def test_chunk_flag_rechunks_every_run_and_keeps_its_instances():
  """``--chunk`` (``chunked``): the batch size of every run changes, its instances do not."""
  base = configs.load_sweep(SEED27)
  variants = {"mjx": base, **weq.shifted(base, 1e-6, weq.SPREAD_SHIFTS, backend="mjx")}
  got = weq.chunked(variants, 256)
  assert set(got) == set(variants) and {v.chunk for v in got.values()} == {256}
  assert {v.n_chunks for v in got.values()} == {8} and base.chunk == 1024
  for k in ("mjx", "shift-half"):
    a, b = sweep.plan(variants[k]), sweep.plan(got[k])
    assert [(p.instance, p.params, p.cell) for p in a] == [(p.instance, p.params, p.cell) for p in b]
  assert weq.chunked({"mjx": base}, 10 ** 6)["mjx"].chunk == base.instances


@pytest.mark.parametrize("main", [weq.window_main, weq.backend_main])
def test_runs_flag_names_only_the_four_runs(main, capsys):
  one_line.assert_one_line(main, ["x.toml", "--runs", "shift_plus"], "--runs", capsys)


def test_chosen_runs_keep_the_studys_order():
  assert weq.chosen_runs(None, weq.BACKEND_RUNS) == list(weq.BACKEND_RUNS)
  assert weq.chosen_runs(["shift-", "mjx"], weq.BACKEND_RUNS) == ["mjx", "shift-"]


def _write(path, table):
  import csv
  cols = list(table)
  with open(path, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(cols)
    for i in range(len(table["index"])):
      w.writerow([table[c][i] for c in cols])


def test_documents_table_counts_changes_and_says_when_one_shift_stands_in(tmp_path):
  full = _table(FULL, [10.0, 20.0, 5.0, 8.0])
  runs = {"full": full, "window": _table(["success"] * 4, [10.0, 20.15, 5.0, 8.0]),
          "shift-": _table(["error", "success", "error", "success"], [10.0, 19.8, 5.0, 8.0]),
          "shift+": _table(["success", "success", "error", "error"], [10.0, 20.5, 5.0, 8.0])}
  for name, table in runs.items():
    _write(tmp_path / f"{name}.csv", table)
  data = lambda names: ", ".join(f"{n}={n}.csv" for n in names)  # noqa: E731
  one = weq.runs_table(tmp_path, {"data": data(["full", "window", "shift-"]), "missing": "lost"})
  # The window changes instance 2 (error -> success), the -1 um shift instance 0.
  assert "| window | 1 (1 on instances no shift changes; 0 overflows) |" in one
  assert "| shift- 1 um | 1 |" in one and "shift+" not in one.split("Over")[0]
  assert "standing in for both shifts (lost)" in one and "**PASS**" in one
  both = weq.runs_table(tmp_path, {"data": data(["full", "window", "shift-", "shift+"])})
  assert "standing in" not in both and "| shift+ 1 um | 1 |" in both
  assert "**PASS**" in both
  # Instance 1 completes in every run and no shift changes it: the shifts move its CT by
  # 0.2 s (-1 um) and 0.5 s (+1 um). A window moving it 0.3 s fails against the -1 um shift
  # alone and passes against both.
  _write(tmp_path / "window.csv", _table(["success"] * 4, [10.0, 20.3, 5.0, 8.0]))
  assert "**FAIL** on the maximum of ct" in weq.runs_table(
      tmp_path, {"data": data(["full", "window", "shift-"])})
  assert "**PASS**" in weq.runs_table(tmp_path, {"data": data(["full", "window", "shift-", "shift+"])})
  # A changed route: the window moves instance 1's CT by 12 s, the shifts by under 1 s.
  _write(tmp_path / "window.csv", _table(["success"] * 4, [10.0, 32.0, 5.0, 8.0]))
  jumps = weq.runs_table(tmp_path, {"data": data(["full", "window", "shift-", "shift+"])})
  assert "| window | 1 | 1 | 0 |" in jumps and "| shift+ | 0 | 0 | 0 |" in jumps
  _write(tmp_path / "window.csv", _table(["success"] * 4, [10.0, 20.15, 5.0, 8.0]))
  # Committed data is gzipped: results.read_table reads a .csv.gz as its .csv.
  import gzip
  for name in runs:
    (tmp_path / f"{name}.csv.gz").write_bytes(gzip.compress((tmp_path / f"{name}.csv").read_bytes()))
  gz = ", ".join(f"{n}={n}.csv.gz" for n in ["full", "window", "shift-"])
  assert weq.runs_table(tmp_path, {"data": gz}) == weq.runs_table(
      tmp_path, {"data": data(["full", "window", "shift-"])})


def test_documents_table_names_what_its_data_lacks(tmp_path):
  with pytest.raises(ValueError, match="give full=, window= and shift"):
    weq.runs_table(tmp_path, {"name": "t", "data": "full=a.csv, window=b.csv"})


def test_backend_table_counts_the_c_backends_changes_against_mjx(tmp_path):
  """The C backend's table (``backend_table``): MJX is the reference, C the variant, held to
  the shifts; one shift may stand in for both."""
  runs = {"mjx": _table(FULL, [10.0, 20.0, 5.0, 8.0]),
          "c": _table(["success"] * 4, [10.0, 20.15, 5.0, 8.0]),
          "shift-": _table(["error", "success", "error", "success"], [10.0, 19.8, 5.0, 8.0]),
          "shift+": _table(["success", "success", "error", "error"], [10.0, 20.5, 5.0, 8.0])}
  for name, table in runs.items():
    _write(tmp_path / f"{name}.csv", table)
  data = lambda names: ", ".join(f"{n}={n}.csv" for n in names)  # noqa: E731
  both = weq.backend_table(tmp_path, {"data": data(["mjx", "c", "shift+", "shift-"])})
  # C changes instance 2 (error -> success); each shift changes one other instance.
  assert "| c | 0 | 4 | 1 |" in both and "| mjx | 1 | 3 | - |" in both
  assert "| shift+ | 2 | 2 | 1 |" in both and "**PASS**" in both and "standing in" not in both
  one = weq.backend_table(tmp_path, {"data": data(["mjx", "c", "shift-"]), "missing": "stopped"})
  assert "standing in for both shifts (stopped)" in one and "shift+" not in one.split("Rounding")[0]
  # C moving instance 1's CT by 0.3 s is beyond the -1 um shift's 0.2 s (the tolerance 0.05).
  _write(tmp_path / "c.csv", _table(["success"] * 4, [10.0, 20.3, 5.0, 8.0]))
  assert "**FAIL**" in weq.backend_table(tmp_path, {"data": data(["mjx", "c", "shift-"])})
  with pytest.raises(ValueError, match="give mjx=, c= and"):
    weq.backend_table(tmp_path, {"name": "t", "data": "mjx=mjx.csv, shift-=shift-.csv"})


def _spread_tables(c_outcomes, c_ct=(10.0, 20.0, 5.0, 8.0, 9.0)):
  """Five instances: MJX, C, and the four probes; probe k flips instance k's outcome
  (probe 0 also instance 4)."""
  mjx = ["success", "success", "error", "success", "success"]
  ct = [10.0, 20.0, 5.0, 8.0, 9.0]
  flip = {"success": "timeout", "error": "success"}
  tables = {"mjx": _table(mjx, ct), "c": _table(list(c_outcomes), list(c_ct))}
  for k, name in enumerate(weq.SPREAD_SHIFTS):
    o = list(mjx)
    o[k] = flip[o[k]]
    if k == 0:
      o[4] = flip[o[4]]
    tables[name] = _table(o, [c + 0.1 * (k + 1) for c in ct])  # CT moved 0.1-0.4 s
  return tables


def test_spread_criterion_holds_the_variant_to_the_largest_probe():
  """``passed_spread``: no more outcomes changed than the most-changing of four probes (here
  2, 1, 1, 1), and no metric moved further than the probes' largest; ``passed`` holds it to
  the gentlest (1). The four probes move every start by +-1 and +-0.5 um."""
  assert sorted(weq.SPREAD_SHIFTS.values()) == [-1.0, -0.5, 0.5, 1.0]
  two = ["timeout", "timeout", "error", "success", "success"]  # C flips instances 0 and 1
  cmp = weq.backend_compare(_spread_tables(two))
  assert cmp["shifts"] == list(weq.SPREAD_SHIFTS) and cmp["shift_counts"] == [2, 1, 1, 1]
  assert cmp["sensitive"] == [0, 1, 2, 3, 4] and weq.passed_spread(cmp) and not weq.passed(cmp)
  three = ["timeout", "timeout", "success", "success", "success"]
  assert not weq.passed_spread(weq.backend_compare(_spread_tables(three)))
  # Instance 4 is robust where probe 0 leaves it: the probes move its CT by 0.2-0.4 s.
  def metric(c_ct4):
    tables = _spread_tables(["success", "success", "error", "success", "success"],
                            c_ct=(10.0, 20.0, 5.0, 8.0, c_ct4))
    tables["shift+"]["outcome"][tables["shift+"]["index"] == 4] = "success"
    return weq.backend_compare(tables)
  cmp = metric(9.35)  # beyond the gentlest probe's 0.1, within the largest's 0.4
  assert cmp["complete"] == 1 and weq.within(cmp, "ct") and weq.passed_spread(cmp)
  cmp = metric(9.5)
  assert abs(cmp["max_diff"]["window"]["ct"] - 0.5) < 1e-9 and not weq.within(cmp, "ct")
  assert not weq.passed_spread(cmp)


def _spread_folder(folder):
  """The six runs of ``_spread_tables`` (C flipping instances 0 and 1) as results files in
  ``folder``; returns (the tables, a documents' table ``data`` line naming them)."""
  tables = _spread_tables(["timeout", "timeout", "error", "success", "success"])
  for name, table in tables.items():
    _write(folder / f"{name}.csv", table)
  return tables, ", ".join(f"{n}={n}.csv" for n in tables)


def test_backend_table_gives_the_spread_verdict_with_four_probes(tmp_path):
  tables, data = _spread_folder(tmp_path)
  text = weq.backend_table(tmp_path, {"data": data})
  assert "| shift+half |" in text and "| shift-half |" in text
  assert "passed_spread" in text and "**PASS**, the C backend changing 2 outcomes" in text
  assert "beyond the probes' largest and the tolerance: none." in text
  two = weq.backend_table(tmp_path, {"data": ", ".join(f"{n}={n}.csv" for n in ("mjx", "c", "shift+", "shift-"))})
  assert "passed_spread" not in two


@pytest.mark.parametrize("changed,probes", [(3, [2, 1, 1, 1]), (25, [20, 31, 24, 27]),
                                            (0, [5, 0, 2, 1]), (60, [10, 12, 9, 11])])
def test_rate_bound_is_the_clopper_pearson_bound_of_the_conditional_binomial(changed, probes):
  """``rate_bound``: given c + S changes, c ~ Binomial(c + S, r / (r + k)); at the bound
  r_u the chance of c or fewer is 5 % (the oracle: scipy's binomial CDF), and a larger count
  for the variant gives a larger bound."""
  from scipy import stats
  r = weq.rate_bound(changed, probes)
  k, n = len(probes), changed + sum(probes)
  assert stats.binom.cdf(changed, n, r / (r + k)) == pytest.approx(0.05, rel=1e-6)
  assert weq.rate_bound(changed + 1, probes) > r
  assert weq.rate_bound(0, [0, 0, 0, 0]) == 0.0 and weq.rate_bound(2, [0, 0, 0, 0]) == float("inf")


def _rate_tables(n, c_flips, probe_flips, c_shift=0.0):
  """``n`` instances, all successes on MJX (CT 10 s); the C run flips the first ``c_flips``
  to timeouts, probe k flips ``probe_flips[k]`` instances from the end; on the rest the C
  run moves CT by ``c_shift`` and probe k by 0.01 (k + 1) s."""
  mjx = _table(["success"] * n, [10.0] * n)
  c = ["timeout"] * c_flips + ["success"] * (n - c_flips)
  tables = {"mjx": mjx, "c": _table(c, [10.0 + c_shift] * n)}
  for k, name in enumerate(weq.SPREAD_SHIFTS):
    f = probe_flips[k]
    tables[name] = _table(["success"] * (n - f) + ["timeout"] * f, [10.0 + 0.01 * (k + 1)] * n)
  return weq.backend_compare(tables)


def test_rate_criterion_bounds_the_change_rate_and_the_metric_quantiles():
  """``passed_rate`` (registered before seed 27 ran): C as good as a probe passes, C
  changing outcomes three times as often fails, and so does a CT quantile beyond twice the
  probes' mean (0.025 s) and the 0.05 s tolerance; without the four probes it cannot pass."""
  as_probe = _rate_tables(2000, 25, [24, 26, 23, 27])
  assert weq.rate_bound(25, [24, 26, 23, 27]) < weq.RATE_MARGIN and weq.passed_rate(as_probe)
  assert not weq.passed_rate(_rate_tables(2000, 75, [24, 26, 23, 27]))
  assert weq.passed_rate(_rate_tables(2000, 25, [24, 26, 23, 27], c_shift=0.049))
  assert not weq.passed_rate(_rate_tables(2000, 25, [24, 26, 23, 27], c_shift=0.06))
  assert "**FAIL**" in weq.rate_verdict(_rate_tables(2000, 25, [24, 26, 23, 27], c_shift=0.06))
  two = {k: v for k, v in as_probe.items()}
  two["shifts"] = ["shift+", "shift-"]
  assert not weq.passed_rate(two)


def test_backend_table_gives_the_rate_verdict_where_its_meta_asks(tmp_path):
  tables, data = _spread_folder(tmp_path)
  assert "passed_rate" not in weq.backend_table(tmp_path, {"data": data})
  text = weq.backend_table(tmp_path, {"data": data, "criterion": "rate"})
  cmp = weq.backend_compare(tables)
  assert f"passed_rate`, registered 2026-12-25 before seed 27 ran; the verdict for this sample): {weq.rate_verdict(cmp)}." in text
  assert "the verdict for this sample): **PASS**, the C backend changing 2 outcomes" not in text
  assert text.count("| ct |") == 2 and "the probes' mean p50 / p90 / p99" in text


def test_sensitivity_table_counts_one_engines_own_shift_changes_per_maze(tmp_path):
  """``sensitivity_table`` (a description): the instances any shift changes, per maze
  family, with the Wilson interval; a shift run of other instances is refused."""
  ref = _table(["success", "timeout", "success", "error"], [1.0, 2.0, 3.0, 4.0])
  ref["maze"] = np.array(["gen:5", "maze3", "maze3", "gen:7"])[::-1].copy()
  plus = {k: v.copy() for k, v in ref.items()}
  plus["outcome"][plus["index"] == 1] = "success"  # maze3's instance 1
  minus = {k: v.copy() for k, v in ref.items()}
  minus["outcome"][minus["index"] == 0] = "timeout"  # gen's instance 0
  for name, table in (("ref", ref), ("plus", plus), ("minus", minus)):
    _write(tmp_path / f"{name}.csv", table)
  text = weq.sensitivity_table(tmp_path, {"data": "ref=ref.csv, shift+=plus.csv, shift-=minus.csv"})
  assert "| shift+ | 1 | 3 | 0 | 1 |" in text and "| shift- | 1 | 1 | 2 | 1 |" in text
  assert "| gen | 1 of 2 | 50.0 % (" in text and "| maze3 | 1 of 2 | 50.0 % (" in text
  assert "| all | 2 of 4 | 50.0 % (15.0 %-85.0 %) |" in text
  other = {k: v[:3] for k, v in ref.items()}
  _write(tmp_path / "other.csv", other)
  with pytest.raises(ValueError, match="shift- holds other instances"):
    weq.sensitivity_table(tmp_path, {"data": "ref=ref.csv, shift-=other.csv"})
