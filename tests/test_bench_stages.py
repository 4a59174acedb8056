"""docs/BENCHMARKS.md's per-stage table is the render of its committed JSON
(scripts/bench_stages.py; docs/bench/cpu_panda_stages.json)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

from mjx_explorer.study import bench_stages
from mjx_explorer.study import doc_tables

ROOT = Path(__file__).resolve().parents[1]

DOC = ROOT / "docs" / "BENCHMARKS.md"
DATA = ROOT / "docs" / "bench" / "cpu_panda_stages.json"


def _data() -> dict:
  return json.loads(DATA.read_text(encoding="utf-8"))


def test_the_stage_table_is_the_render_of_its_json():
  data = _data()
  written = doc_tables.read_section(DOC, bench_stages.KEY.format(robot=data["robot"]), "bench")
  assert written is not None, "no stages section in docs/BENCHMARKS.md"
  assert written == bench_stages.render(data)


def test_a_changed_number_changes_the_table():
  data = _data()
  other = copy.deepcopy(data)
  other["one_step"]["lean"]["bytes accessed"] *= 1.01
  assert bench_stages.render(other) != bench_stages.render(data)
  other = copy.deepcopy(data)
  other["alone"][0]["xla_cost"]["bytes accessed"] += 1e3 * data["batch"]
  assert bench_stages.render(other) != bench_stages.render(data)


def test_every_stage_has_a_row_in_both_configs():
  data = _data()
  names = [a["stage"] for a in data["alone"] if a["config"] == "general"]
  assert names == [a["stage"] for a in data["alone"] if a["config"] == "shipped"]
  assert names[0] == "kinematics" and names[-1] == "physics" and len(names) == 11
