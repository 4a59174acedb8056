"""Regression oracle: today's code against the "before" files of tests/data/regression/.

The files (README.md there gives the commands, commit and versions) are compared as text:
equal text means bit-equal floats, since every float is written as its shortest round-trip
text. Only timings are left out: history.csv's ``wall_s`` and census.json's ``seconds``.

XLA compiles the batch width into the floats, so a subset is only reproducible at the
width it ran at. What runs by default (about 2 min on 2 CPU cores):

- the sweep's first chunk: sweep_small with ``instances = 32`` runs chunk 0 alone, at the
  same width of 32 lanes and in the same 40-wall scene, so its rows are rows 0-31;
- every planned instance of the sweep (instance and Params columns of all 64 rows) and
  every planned case of the census (case, family, length, limit: no simulation);
- the tuning config's starting point (the first history row's parameters).

The census runs its 36 cases as one batch of 36 lanes and the first tuning iteration
compiles the gradient program for minutes, so no cheaper subset of either reproduces its
rows: the full comparisons are marked ``slow`` (deselected by default; run them with
``python -m pytest -m slow tests/test_regression.py``, about 15 min).
"""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

import conftest
import oracle_compare
from mjx_explorer import xla_flags
from mjx_explorer import cli
from mjx_explorer import params as params_lib

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "regression"
SWEEP = ROOT / "examples" / "sweep_small.toml"
TUNE = ROOT / "examples" / "tune_small.toml"
CENSUS_ARGS = ["--per-shipped", "2", "--n-gen", "4", "--seed", "1", "--backend", "mjx"]  # pinned
CHUNK = 32
EXACT = conftest.exact_oracle()
"""Whether this process compiles the oracles' program (their ISA cap on a host like theirs):
compare text, else tolerances."""


def _lines(path: Path) -> list[str]:
  return path.read_text(encoding="utf-8").splitlines(keepends=True)


def _without(lines: list[str], column: str) -> list[list[str]]:
  rows = list(csv.reader(lines))
  j = rows[0].index(column)
  return [r[:j] + r[j + 1:] for r in rows]


def _stored_columns(lines: list[str], header: list[str]) -> list[str]:
  """``lines`` (a results.csv of today's schema) cut to the stored file's ``header``: columns
  added since the oracle was made (new Params fields, new metrics) are left out, every
  stored column is compared as text."""
  rows = list(csv.reader(lines))
  j = [rows[0].index(c) for c in header]
  buf = io.StringIO()
  csv.writer(buf, lineterminator="\n").writerows([[r[i] for i in j] for r in rows])
  return buf.getvalue().splitlines(keepends=True)


def _sweep_config(tmp_path: Path, instances: int) -> Path:
  text = SWEEP.read_text(encoding="utf-8")
  old = "instances = 64"
  assert old in text
  path = tmp_path / "sweep_small.toml"
  path.write_text(text.replace(old, f"instances = {instances}", 1), encoding="utf-8")
  return path


# ---------------------------------------------------------------------------- by default


def test_sweep_first_chunk_reproduces_rows_0_to_31(tmp_path):
  before = _lines(DATA / "sweep_small_results.csv")
  assert len(before) == 1 + 64
  out = tmp_path / "out"
  assert cli.main(["sweep", str(_sweep_config(tmp_path, CHUNK)), "--out", str(out),
                   "--quiet"]) == 0
  after = _stored_columns(_lines(out / "results.csv"), next(csv.reader(before[:1])))
  if EXACT:
    assert after == before[:1 + CHUNK]
  else:  # another instruction set: the stated tolerances (tests/oracle_compare.py)
    assert oracle_compare.differences(oracle_compare.rows(before[:1 + CHUNK]),
                                      oracle_compare.rows(after)) == []


def test_oracle_instruction_set_is_pinned():
  """The cause of the cross-machine failure (issue 26): XLA compiles for the host's ISA, so an
  unpinned run on an AVX-512 host and one on an AVX2 host round differently (README there).
  The suite pins the oracle's ISA unless the caller chose another cap (x86-64 hosts only)."""
  import platform
  if platform.machine().lower() not in ("x86_64", "amd64"):
    pytest.skip("not an x86-64 host: no ISA cap, the oracles compare to tolerances")
  assert xla_flags.max_isa() is not None
  if xla_flags.host_isa() not in (None, conftest.ORACLE_ISA):
    assert not EXACT  # a host unlike the oracles' compares to tolerances (conftest)


def test_tolerances_can_fail():
  """The tolerance comparison on hand-made tables: a shifted CT, four flipped outcomes and a
  force offset on every row each break it; rounding-level noise does not."""
  base = [{"index": str(i), "maze": "m", "outcome": "success", "ct": "10.0", "ed": "0.5",
           "f_avg": "5.0", "f_peak": "9.0", "dx_max": "0.02"} for i in range(32)]
  diff = oracle_compare.differences
  assert diff(base, [dict(r, f_avg="5.0000001") for r in base]) == []
  assert diff(base, [dict(r, ct="10.2") if r["index"] == "3" else r for r in base])
  flipped = [dict(r, outcome="error") if int(r["index"]) < 4 else r for r in base]
  assert diff(base, flipped) and diff(base, flipped[:-1])
  assert diff(base, [dict(r, f_avg="5.5") for r in base])
  assert diff(base, flipped[:3] + base[3:]) == []


def test_sweep_plans_every_instance_as_before():
  from mjx_explorer.study import configs, results, sweep
  before = list(csv.reader(_lines(DATA / "sweep_small_results.csv")))
  now = list(results.columns())
  assert set(before[0]) <= set(now)  # columns are only ever added
  n = len(results.INSTANCE_COLUMNS) + len(params_lib.FIELDS)
  stored = [c for c in now[:n] if c in before[0]]
  planned = sweep.plan(configs.load_sweep(SWEEP))
  cells = [dict(zip(now[:n], results.instance_cells(p))) for p in planned]
  assert [[c[k] for k in stored] for c in cells] == [
      [r[before[0].index(k)] for k in stored] for r in before[1:]]


def test_census_plans_every_case_as_before():
  from mjx_explorer.study import census
  before = json.loads((DATA / "census_results.json").read_text(encoding="utf-8"))["rows"]
  cases = census.plan_census(per_shipped=2, n_gen=4, seed=1)
  keys = ("case", "family", "length", "limit")
  assert [census.planned_row(c) for c in cases] == [{k: r[k] for k in keys} for r in before]


def test_tuning_starts_where_it_did():
  from mjx_explorer.study import tune
  before = _without(_lines(DATA / "tune_small_history.csv"), "wall_s")
  config = tune.load_config(TUNE)
  header, first = before[0], before[1]
  start = {k: repr(float(v)) for k, v in config.init.items()}
  assert [first[header.index(k)] for k in config.names] == [start[k] for k in config.names]


# -------------------------------------------------------------------------------- slow


@pytest.mark.slow
def test_full_sweep_is_text_identical(tmp_path):
  out = tmp_path / "out"
  assert cli.main(["sweep", str(SWEEP), "--out", str(out), "--quiet"]) == 0
  before = _lines(DATA / "sweep_small_results.csv")
  after = _stored_columns(_lines(out / "results.csv"), next(csv.reader(before[:1])))
  if EXACT:
    assert after == before
  else:
    assert oracle_compare.differences(oracle_compare.rows(before),
                                      oracle_compare.rows(after)) == []


@pytest.mark.slow
@pytest.mark.skipif(not EXACT, reason="text oracle of the oracles' ISA only (a tuning "
                    "history has no outcome table to compare to tolerances)")
def test_full_tune_history_is_text_identical_but_wall_time(tmp_path):
  out = tmp_path / "out"
  assert cli.main(["tune", str(TUNE), "--out", str(out), "--quiet"]) == 0
  assert (_without(_lines(out / "history.csv"), "wall_s")
          == _without(_lines(DATA / "tune_small_history.csv"), "wall_s"))


@pytest.mark.slow
@pytest.mark.skipif(not EXACT, reason="text oracle of the oracles' ISA only")
def test_full_census_is_text_identical_but_seconds(tmp_path):
  out = tmp_path / "out"
  subprocess.run([sys.executable, str(ROOT / "scripts" / "census.py"), "census", "--out",
                  str(out), *CENSUS_ARGS], check=True, cwd=ROOT, capture_output=True)
  after = json.loads((out / "census.json").read_text(encoding="utf-8"))
  before = json.loads((DATA / "census_results.json").read_text(encoding="utf-8"))
  for d in (after, before):
    d.pop("seconds")
  assert json.dumps(after, indent=1) == json.dumps(before, indent=1)
