"""scripts/gpu_jobs.sh, the one file of GPU calls (docs/BENCHMARKS.md queues its jobs by name):
its usage line names exactly the jobs it has, and the jobs the documents queue exist. No GPU:
the script is read as text."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = (ROOT / "scripts" / "gpu_jobs.sh").read_text(encoding="utf-8")


def jobs() -> set[str]:
  return set(re.findall(r"^    ([a-z_0-9]+)\)", SCRIPT, flags=re.M))


def test_usage_line_names_every_job():
  usage = re.search(r"JOB\.\.\. \(([^)]*)\)", SCRIPT, flags=re.S).group(1)
  listed = {w.strip(" #\n") for w in usage.replace("\n#", " ").split(",")}
  assert listed == jobs()


def test_queued_jobs_exist():
  """Every ``gpu_jobs.sh NAME`` in docs/BENCHMARKS.md and docs/TUNING.md is a job."""
  for doc in ("docs/BENCHMARKS.md", "docs/TUNING.md"):
    text = (ROOT / doc).read_text(encoding="utf-8")
    named = set(re.findall(r"gpu_jobs\.sh\s+([a-z_0-9]+)", text))
    assert named and named <= jobs(), (doc, named - jobs())
