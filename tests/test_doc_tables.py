"""Issue 26 item 5: every generated table of docs/ (a ``docs/tables/*.meta.json``) equals
what its committed raw data give, and the marker code shared with FIDELITY.md round-trips.
No simulation: the renderers read committed CSV/JSON only."""

import json
import re
from pathlib import Path

import pytest

from mjx_explorer.study import doc_tables
from mjx_explorer.study import table_inputs

ROOT = Path(__file__).resolve().parents[1]
METAS = doc_tables.metas(ROOT)
PROVENANCE = ("name", "doc", "kind", "data", "scale", "command", "commit", "date", "machine")


def test_there_are_generated_tables():
  assert {m["doc"] for m in METAS} >= {"docs/REPRODUCTION.md", "docs/FIDELITY.md"}


def test_one_registry_and_unique_sections():
  """Every meta's kind is a renderer of the one registry (FIDELITY.md's included), and no two
  metas write the same section of a document."""
  assert all(m["kind"] in doc_tables.KINDS for m in METAS)
  keys = [(m["doc"], m.get("prefix", doc_tables.PREFIX), m["name"]) for m in METAS]
  assert len(set(keys)) == len(keys)


def test_fidelity_sections_through_the_registry(tmp_path):
  """scripts/fidelity_report.py's path: write_all(doc=FIDELITY.md) on a copy of the document
  with its sections emptied gives back the committed document byte for byte."""
  import re
  doc = "docs/FIDELITY.md"
  text = (ROOT / doc).read_text(encoding="utf-8")
  emptied = re.sub(r"(<!-- fidelity:([\w.-]+) -->\n).*?(<!-- /fidelity:\2 -->\n)", r"\1\3",
                   text, flags=re.S)
  assert emptied != text
  root = tmp_path
  (root / "docs").mkdir()
  (root / doc).write_text(emptied, encoding="utf-8")
  for sub in ("docs/fidelity", "docs/tables", "examples", "scenes", "mazes"):
    if (ROOT / sub).exists():
      (root / sub).symlink_to(ROOT / sub)
  done = doc_tables.write_all(root, doc=doc)
  assert len(done) == len(doc_tables.metas(ROOT, doc=doc)) >= 5
  assert (root / doc).read_text(encoding="utf-8") == text


@pytest.mark.parametrize("meta", METAS, ids=[m["name"] for m in METAS])
def test_generated_table_equals_its_data(meta):
  missing = [k for k in PROVENANCE if not meta.get(k)]
  assert not missing, f"{meta['name']}: meta lacks {missing}"
  for p in table_inputs.paths(ROOT, meta):
    assert p.is_file(), f"{meta['name']}: data {p} missing"
  assert doc_tables.read_written(meta, ROOT) == doc_tables.render(meta, ROOT), \
      f"{meta['doc']}: {meta['name']} differs from its data: run python scripts/doc_tables.py"


def test_sections_round_trip_and_a_changed_number_is_caught(tmp_path):
  doc = tmp_path / "d.md"
  doc.write_text("# t\n\nprose\n", encoding="utf-8")
  text = doc_tables.section("x", "*made here*", "| a |\n|---|\n| 1 |")
  doc_tables.write_section(doc, "x", text)
  assert doc_tables.read_section(doc, "x") == text
  doc_tables.write_section(doc, "x", text)  # idempotent: replaced, not appended again
  assert doc.read_text(encoding="utf-8").count("<!-- table:x -->") == 1
  doc.write_text(doc.read_text(encoding="utf-8").replace("| 1 |", "| 2 |"), encoding="utf-8")
  assert doc_tables.read_section(doc, "x") != text
  assert doc_tables.read_section(doc, "y") is None
  assert doc_tables.read_section(doc, "x", prefix="fidelity") is None


def test_check_fails_on_a_stale_table(tmp_path):
  """``stale`` (what scripts/doc_tables.py --check reports) names a table whose text moved."""
  meta = next(m for m in METAS if m["kind"] == "calibration-profiles")
  for p in [meta["doc"], *([meta["data"]] if isinstance(meta["data"], str) else meta["data"])]:
    (tmp_path / p).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / p).write_bytes((ROOT / p).read_bytes())
  (tmp_path / doc_tables.META_DIR).mkdir(parents=True)
  (tmp_path / doc_tables.META_DIR / "t.meta.json").write_text(json.dumps(meta), encoding="utf-8")
  assert doc_tables.stale(tmp_path) == []
  doc = tmp_path / meta["doc"]
  old = doc_tables.read_section(doc, meta["name"])
  doc.write_text(doc.read_text(encoding="utf-8").replace(old, old.replace("| 4/4 |", "| 3/4 |", 1)),
                 encoding="utf-8")
  assert doc_tables.stale(tmp_path) == [meta["name"]]


DOCS = ("docs/REPRODUCTION.md", "docs/ROBUSTNESS.md", "docs/PASSIVITY.md", "docs/TUNING.md",
        "docs/CALIBRATION.md", "docs/BENCHMARKS.md")


def closing_list(text: str) -> str:
  """The "Tables without committed raw data" section, up to the next ``## `` heading (other
  sections, each between its own markers, may follow it)."""
  tail = text.split("## Tables without committed raw data", 1)[1]
  return tail.split("\n## ", 1)[0]


@pytest.mark.parametrize("doc", DOCS)
def test_every_marked_table_has_its_meta_and_unbacked_ones_are_listed(doc):
  """Every ``table:`` section of the document has a meta file (no hand-edited orphan), and
  each "raw data not committed" table is one bullet of the closing section."""
  text = (ROOT / doc).read_text(encoding="utf-8")
  marked = re.findall(r"^<!-- table:([\w.-]+) -->$", text, re.M)
  assert sorted(marked) == sorted(m["name"] for m in METAS
                                 if m["doc"] == doc and m.get("prefix", "table") == "table")
  assert len(set(marked)) == len(marked)
  assert "## Tables without committed raw data" in text, doc
  notes = text.count("\nraw data not committed: ")
  bullets = sum(line.startswith("- ") for line in closing_list(text).splitlines())
  assert notes == bullets, f"{doc}: {notes} tables marked, {bullets} listed"


def test_every_bench_section_has_its_json_or_says_it_has_none():
  """BENCHMARKS.md: every ``bench:`` section the benchmark scripts wrote is either re-rendered
  from its committed --json (a meta of kind bench-section, checked by
  test_generated_table_equals_its_data) or followed by its "raw data not committed" line."""
  doc = "docs/BENCHMARKS.md"
  text = (ROOT / doc).read_text(encoding="utf-8")
  keys = re.findall(r"^<!-- bench:(.+?) -->$", text, re.M)
  assert len(set(keys)) == len(keys) and keys
  backed = {m["name"] for m in METAS if m["doc"] == doc and m.get("prefix") == "bench"}
  assert backed <= set(keys), f"metas without a section: {backed - set(keys)}"
  for key in set(keys) - backed:
    after = text.split(f"<!-- /bench:{key} -->\n", 1)[1].lstrip("\n")
    assert after.startswith("raw data not committed: "), \
        f"{doc}: section {key!r} has neither a committed --json (docs/tables meta) nor the label"


def test_job_log_rows_are_the_logs_timing_lines(tmp_path):
  (tmp_path / "call.log").write_text("GPU\n== sweep: rc 0 in 210 s\nsize 13 walls\n== bench_sizes: rc 124 in 375 s\n")
  meta = {"name": "t", "data": "call.log"}
  both = doc_tables.bench_job_log(tmp_path, meta)
  assert "| sweep | 0 | 210 |" in both and "| bench_sizes | 124 | 375 |" in both
  assert "bench_sizes" not in doc_tables.bench_job_log(tmp_path, {**meta, "jobs": ["sweep"]})
  (tmp_path / "call.log").write_text("GPU\nno timings\n")
  with pytest.raises(ValueError, match="no '== JOB"):
    doc_tables.bench_job_log(tmp_path, meta)


def test_scene_cost_table_reads_its_json(tmp_path):
  """The scene-cost kind: one row per scene from its JSON, and the split's line only where
  the JSON has one."""
  scene = {"contact_slots": 10, "by_bodies": {"peg - world": 10}, "constraint_rows": 31,
           "nv": 7, "kb_per_step": 1234.4, "mflop_per_step": 0.5}
  data = {"with_clutter_slots": {**scene, "contact_slots": 42}, "without_clutter_slots": scene}
  (tmp_path / "docs").mkdir()
  (tmp_path / "docs" / "c.json").write_text(json.dumps(data))
  meta = {"name": "t", "kind": "scene-cost", "data": "docs/c.json"}
  text = doc_tables.scene_cost(tmp_path, meta)
  assert "| the sample's (clutter slots) | 42 | peg - world 10 | 31 | 7 | 1,234 | 0.50 |" in text
  assert "| without the clutter slots | 10 |" in text and "2 s in both" not in text
  data["split"] = {"instances": ["maze1"], "outcomes_equal": False,
                   "seconds_with_compile": {"clutter slots": 9.0, "none": 4.0},
                   "max_abs_difference": {"dx_max": 1e-6, "f_avg": 0.5, "f_peak_true": 2.0}}
  (tmp_path / "docs" / "c.json").write_text(json.dumps(data))
  assert "outcomes differ" in doc_tables.scene_cost(tmp_path, meta)


def test_launch_model_table_reads_its_json(tmp_path):
  row = {"commit": "abc1234", "device": "NVIDIA H200", "batch": 16384,
         "bare_env_steps_per_s": 8e6, "explorer_env_steps_per_s": 6e6, "time_ratio": 0.75,
         "ops_bare": 600, "ops_explorer": 800, "ops_ratio": 0.75}
  (tmp_path / "docs").mkdir()
  (tmp_path / "docs" / "l.json").write_text(json.dumps({"rows": [row]}))
  text = doc_tables.launch_model(tmp_path, {"name": "t", "kind": "launch-model",
                                            "data": "docs/l.json"})
  assert "| abc1234 | H200 | 16384 | 8.00 M | 6.00 M | 0.75 | 600 / 800 | 0.75 |" in text
