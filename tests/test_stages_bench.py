"""scripts/bench_stages.py's inputs beyond the measurement: ``--before`` (an earlier run kept
under 'before' and rendered as its own columns), ``--notes``, and bad input (exit 2, nothing
written). No measuring: ``--from-json`` on the committed docs/bench/cpu_panda_stages.json."""

from __future__ import annotations

import copy
import json
from pathlib import Path

from mjx_explorer.study import bench_stages

ROOT = Path(__file__).resolve().parents[1]

DATA = ROOT / "docs" / "bench" / "cpu_panda_stages.json"


def _earlier(tmp_path):
  old = json.loads(DATA.read_text(encoding="utf-8"))
  old.pop("before", None)
  old["env"] = dict(old["env"], commit="abc1234", date="2026-01-01")
  for a in old["alone"]:
    if a["stage"] == "planning":
      a["xla_cost"] = {"bytes accessed": 65.0e3 * old["batch"]}
  path = tmp_path / "before.json"
  path.write_text(json.dumps(old), encoding="utf-8")
  return path


def test_before_and_notes_are_kept_and_rendered(tmp_path):
  notes = tmp_path / "notes.txt"
  notes.write_text("first note\n\nsecond note\n", encoding="utf-8")
  out = tmp_path / "out.json"
  assert bench_stages.main(["--from-json", str(DATA), "--before", str(_earlier(tmp_path)),
                            "--notes", str(notes), "--json", str(out)]) == 0
  data = json.loads(out.read_text(encoding="utf-8"))
  assert data["before"]["commit"] == "abc1234"
  assert data["notes"] == ["first note", "second note"]
  text = bench_stages.render(data)
  assert "code abc1234" in text and "- second note" in text
  assert "| planning |" in text and "| 65.00 |" in text.split("| planning |")[1].split("\n")[0]
  other = copy.deepcopy(data)
  shipped = [a for a in other["before"]["alone"] if a["config"] == "shipped"]
  shipped[0]["xla_cost"]["bytes accessed"] += 1e3 * data["batch"]  # the column shows these
  assert bench_stages.render(other) != text


def test_a_bad_before_exits_2_and_writes_nothing(tmp_path, capsys):
  bad = tmp_path / "bad.json"
  bad.write_text(json.dumps({"alone": []}), encoding="utf-8")
  out = tmp_path / "out.json"
  assert bench_stages.main(["--from-json", str(DATA), "--before", str(bad),
                            "--json", str(out)]) == 2
  assert not out.exists()
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and "bad.json" in err[0] and "env" in err[0]
  assert bench_stages.main(["--from-json", str(tmp_path / "none.json"), "--json", str(out)]) == 2
  assert not out.exists()


def test_a_stage_that_writes_nothing_renders_zero():
  data = json.loads(DATA.read_text(encoding="utf-8"))
  data = copy.deepcopy(data)
  for a in data["alone"]:
    if a["config"] == "shipped" and a["stage"] == "delay":
      a["xla_cost"] = {}
  row = bench_stages.render(data).split("| delay |")[1].split("\n")[0]
  assert "nan" not in row and "| 0.00 |" in row
