"""Tables of the documents written from committed raw results (issue 26 item 5).

One mechanism for every generated table of docs/: a section between
``<!-- PREFIX:NAME -->`` and ``<!-- /PREFIX:NAME -->`` markers (``section``,
``read_section``, ``write_section``), a provenance line (what data, which command, commit,
date, machine, scale) and the table rendered from the data by the renderer of the meta
file's ``kind`` (one registry, ``KINDS``, for every document; docs/FIDELITY.md's kinds are
``study.fidelity``'s functions registered here).

Each table has a meta file ``docs/tables/NAME.meta.json``: ``name``, ``doc`` (the document
holding it), ``kind`` (a key of ``KINDS``), ``data`` (one path or a list, under docs/; a
string may be ``label=path, label=path``), ``scale``, ``command``, ``commit``, ``date``,
``machine``, optionally ``prefix`` (the markers' word, default ``table``) and ``script`` (the
entry point the provenance line names, default scripts/doc_tables.py), and the kind's own
options. ``scripts/doc_tables.py`` rewrites the sections, ``--check`` fails on any
difference (scripts/fidelity_report.py does the same for docs/FIDELITY.md alone);
tests/test_doc_tables.py re-renders each.
"""

from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path
from typing import Callable, Mapping

from mjx_explorer.study import stats
from mjx_explorer.study import table_inputs as inputs

PREFIX = "table"
META_DIR = Path("docs/tables")
SCRIPT = "scripts/doc_tables.py"


# ---------------------------------------------------------------------------- the markers


def _pattern(prefix: str, name: str) -> re.Pattern:
  return re.compile(rf"<!-- {re.escape(prefix)}:{re.escape(name)} -->.*?"
                    rf"<!-- /{re.escape(prefix)}:{re.escape(name)} -->\n?", re.S)


def section(name: str, provenance: str, body: str, prefix: str = PREFIX) -> str:
  """The marked section: the opening marker, the provenance line, the body, the closing one."""
  return f"<!-- {prefix}:{name} -->\n{provenance}\n\n{body}\n<!-- /{prefix}:{name} -->\n"


def read_section(doc: str | Path, name: str, prefix: str = PREFIX) -> str | None:
  """The ``name`` section of ``doc`` as written (markers included), or None."""
  m = _pattern(prefix, name).search(Path(doc).read_text(encoding="utf-8"))
  return None if m is None else m.group(0)


def write_section(doc: str | Path, name: str, text: str, prefix: str = PREFIX) -> None:
  """Replaces the ``name`` section of ``doc`` (or appends it) with ``text`` (``section``)."""
  path = Path(doc)
  old = path.read_text(encoding="utf-8")
  pattern = _pattern(prefix, name)
  new = pattern.sub(lambda _: text, old) if pattern.search(old) else old.rstrip("\n") + "\n\n" + text
  path.write_text(new, encoding="utf-8")


# ------------------------------------------------------------------------------ raw data
# (``study.table_inputs``: the readers every renderer shares, here and in other modules)


def _f(x: float, fmt: str) -> str:
  return "-" if not math.isfinite(x) else format(x, fmt)


# ----------------------------------------------------------------------------- renderers



def sweep_maze_profile(root: Path, meta: Mapping) -> str:
  """Per maze and profile of sweeps' results.csv(.gz): n, success with its Wilson 95 %
  interval (in %), aborts, timeouts, and CT, ED, F_avg (estimated), F_peak, dx_max as means
  over the successful runs."""
  rows = [r for p in inputs.paths(root, meta) for r in inputs.read_csv(p)]
  mazes = list(dict.fromkeys(r["maze"] for r in rows))
  head = ("maze", "profile", "n", "success [95 % CI]", "abort (60 N)", "timeout", "CT (s)",
          "ED (m)", "F_avg (N)", "F_peak (N)", "dx_max (m)")
  out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
  for maze in sorted(mazes):
    for prof in inputs.PROFILE_ORDER:
      sel = [r for r in rows if r["maze"] == maze
             and inputs.PROFILE_GAINS.get((inputs.num(r["k_max"]), inputs.num(r["k_min"]))) == prof]
      if not sel:
        continue
      ok = [r for r in sel if r["outcome"] == "success"]
      n, k = len(sel), len(ok)
      lo, hi = stats.wilson(k, n)
      m = {c: inputs.mean([inputs.num(r[c]) for r in ok]) for c in ("ct", "ed", "f_avg", "f_peak", "dx_max")}
      cells = [maze, prof, str(n), f"{k}/{n} = {100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]",
               str(sum(r["outcome"] == "error" for r in sel)),
               str(sum(r["outcome"] == "timeout" for r in sel)),
               _f(m["ct"], ".1f"), _f(m["ed"], ".2f"), _f(m["f_avg"], ".2f"),
               _f(m["f_peak"], ".1f"), _f(m["dx_max"], ".3f")]
      out.append("| " + " | ".join(cells) + " |")
  return "\n".join(out)


def calibration_profiles(root: Path, meta: Mapping) -> str:
  """Per chosen candidate of a calibration's history.csv and profile: successes of the
  starts and the means over the successes of F_avg, dx_max, CT, ED (``study.calibrate``).
  ``meta["rows"]``: [candidate, label of its first row, label of the others]."""
  history = inputs.read_csv(inputs.paths(root, meta)[0])
  maze = meta.get("maze", "maze1")
  head = ("scene", "maze", "profile", "success", "F_avg (N)", "dx_max (m)", "CT (s)", "ED (m)")
  out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
  for cand, first, rest in meta["rows"]:
    row = next(r for r in history if r["candidate"] == str(cand) and r["round"] == "0")
    for i, p in enumerate(inputs.PROFILE_ORDER):
      cells = [first if i == 0 else rest, maze, p,
               f"{int(inputs.num(row[f'{p}_k']))}/{int(inputs.num(row[f'{p}_n']))}",
               _f(inputs.num(row[f"{p}_f_avg"]), ".1f"), _f(inputs.num(row[f"{p}_dx_max"]), ".3f"),
               _f(inputs.num(row[f"{p}_ct"]), ".1f"), _f(inputs.num(row[f"{p}_ed"]), ".2f")]
      out.append("| " + " | ".join(cells) + " |")
  return "\n".join(out)


def census_compare(root: Path, meta: Mapping) -> str:
  """The tables ``scripts/census.py compare`` prints (``study.census.compare_tables``) from
  the run's JSON (``rows``)."""
  from mjx_explorer.study import census  # noqa: PLC0415  (imports jax)
  return census.compare_tables(inputs.read_json(inputs.paths(root, meta)[0])["rows"])




def census_compare_summary(root: Path, meta: Mapping) -> str:
  """The headline of a ``census.py compare`` run: on the generated mazes (self-tuning),
  success per variant, aborts / timeouts, per family, F_avg / CT / ED on the instances both
  variants complete; on the shipped mazes the successes of every profile."""
  from mjx_explorer.study import census  # noqa: PLC0415  (imports jax)
  pair, _ = census.pairs(inputs.read_json(inputs.paths(root, meta)[0])["rows"])
  full = [v for v in pair.values() if len(v) == 2]
  gen = [v for v in full if v[0]["family"].startswith("gen") and v[0]["case"]["profile"] == "self-tuning"]
  shipped = [v for v in full if not v[0]["family"].startswith("gen")]
  both = [v for v in gen if v[0]["outcome"] == "success" and v[1]["outcome"] == "success"]
  ok = lambda sel, var: sum(v[var]["outcome"] == "success" for v in sel)
  cnt = lambda sel, var, o: sum(v[var]["outcome"] == o for v in sel)
  mean = lambda var, key: inputs.mean([inputs.num(v[var][key]) for v in both])
  fa, fb = mean(0, "f_avg"), mean(1, "f_avg")
  lines = ["| | paper | robust |", "|---|---|---|",
           f"| success (95 % Wilson CI) | {inputs.rate(ok(gen, 0), len(gen))} | **{inputs.rate(ok(gen, 1), len(gen))}** |",
           f"| aborts / timeouts | {cnt(gen, 0, 'error')} / {cnt(gen, 0, 'timeout')} | "
           f"{cnt(gen, 1, 'error')} / {cnt(gen, 1, 'timeout')} |"]
  for fam, label in (("gen-corner", "gen-corner (an L corner)"),
                     ("gen-smooth", "gen-smooth (lines and arcs)")):
    sel = [v for v in gen if v[0]["family"] == fam]
    lines.append(f"| {label} | {inputs.rate(ok(sel, 0), len(sel))} | {inputs.rate(ok(sel, 1), len(sel))} |")
  lines += [f"| F_avg on the {len(both)} instances both complete (N) | {fa:.2f} | **{fb:.2f}** "
            f"({fb / fa:.2f} x the paper's) |",
            f"| CT / ED on those (s / m) | {mean(0, 'ct'):.2f} / {mean(0, 'ed'):.2f} | "
            f"{mean(1, 'ct'):.2f} / {mean(1, 'ed'):.2f} |",
            f"| shipped mazes, 3 profiles x {meta.get('starts', 4)} starts | "
            f"{ok(shipped, 0)}/{len(shipped)} | **{ok(shipped, 1)}/{len(shipped)}** |"]
  return "\n".join(lines)


def census_examples(root: Path, meta: Mapping) -> str:
  """One replayable example per failure class (``scripts/census.py examples``' JSON): the
  instance, the paper variant's outcome, the robust variant's, the figure. ``meta["notes"]``:
  per class, text added to the paper cell (``str.format`` of the paper variant's record)."""
  notes = meta.get("notes", {})
  lines = ["| class | instance | paper | robust | figure |", "|---|---|---|---|---|"]
  for e in inputs.read_json(inputs.paths(root, meta)[0]):
    cells = []
    for var in ("paper", "robust"):
      r = e[var]
      cell = {"success": f"success, CT {inputs.num(r['ct']):.1f} s",
              "error": f"error at {inputs.num(r['duration']):.1f} s"}.get(r["outcome"], r["outcome"])
      cells.append(cell + (notes.get(e["class"], "").format(**r) if var == "paper" else ""))
    lines.append(f"| {e['class']} | {e['case']['maze']}, {e['case']['profile']} | {cells[0]} | "
                 f"{cells[1]} | ![]({e['png']}) |")
  return "\n".join(lines)


OUTCOME_NAMES = ("success", "error", "timeout")
"""``loop.metrics.OUTCOMES``: the outcome codes of a metrics JSON."""


def lane_metrics(root: Path, meta: Mapping) -> str:
  """The lanes of a figure's metrics JSON ({lane: metrics}, e.g. scripts/passivity_figure.py's):
  outcome, CT, F_avg, F_peak, injected energy, tank-limited share. ``meta["labels"]``: the
  lanes' labels in the table, in the JSON's order."""
  lanes = inputs.read_json(inputs.paths(root, meta)[0])
  labels = meta.get("labels") or list(lanes)
  lines = ["| lane | outcome | CT (s) | F_avg (N) | F_peak (N) | injected (mJ) | tank-limited steps |",
           "|---|---|---|---|---|---|---|"]
  for label, m in zip(labels, lanes.values(), strict=True):
    out = m["outcome"]
    out = OUTCOME_NAMES[out] if isinstance(out, int) else out
    lines.append(f"| {label} | {out} | {_f(inputs.num(m['ct']), '.3f')} | {_f(inputs.num(m['f_avg']), '.2f')} | "
                 f"{_f(inputs.num(m['f_peak']), '.2f')} | {_f(1e3 * inputs.num(m['e_injected']), '.3g')} | "
                 f"{_f(100 * inputs.num(m['limited_share']), '.2g')} % |")
  return "\n".join(lines)


def tune_history(root: Path, meta: Mapping) -> str:
  """Per iteration of a tune run's history.csv (``study.tune.write``): the objective and
  success rate the estimator followed on the training mazes (the relaxed planner's for
  ``grad``, the exact one's for ``es``), the control steps whose non-finite reverse pass was
  cut, and the parameters the iteration evaluated (the columns between ``wall_s`` and the
  first ``grad_``)."""
  rows = inputs.read_csv(inputs.paths(root, meta)[0])
  cols = list(rows[0])
  names = [c for c in cols[cols.index("wall_s") + 1:] if not c.startswith("grad_")]
  head = ["iteration", "training objective", "training success", "steps cut"] + names
  out = ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
  for r in rows:
    cells = [r["iteration"], _f(inputs.num(r["objective"]), ".2f"), _f(inputs.num(r["success"]), ".2f"),
             r["cut_steps"]] + [_f(inputs.num(r[n]), ".4g") for n in names]
    out.append("| " + " | ".join(cells) + " |")
  return "\n".join(out)


def report_tables(root: Path, meta: Mapping) -> str:
  """The Markdown tables of a command's own report, committed as it wrote it (e.g.
  ``mjx-explorer tune``'s report.md, whose evaluation exists nowhere else), copied verbatim
  in their order, a blank line between: the command's numbers, none retyped."""
  return "\n\n".join(_markdown_tables(inputs.read_bytes(inputs.paths(root, meta)[0]).decode("utf-8")))


def _markdown_tables(text: str) -> list[str]:
  """The Markdown tables of ``text`` (runs of lines starting with ``|``), in order."""
  blocks, cur = [], []
  for line in text.splitlines() + [""]:
    if line.startswith("|"):
      cur.append(line)
    elif cur:
      blocks.append("\n".join(cur))
      cur = []
  return blocks


def _calibration(root: Path, meta: Mapping):
  """The calibration config (``meta["config"]``) and the history of ``meta["data"]``."""
  from mjx_explorer import user_input  # noqa: PLC0415
  from mjx_explorer.study import calibrate as cal  # noqa: PLC0415
  from mjx_explorer.study import calibrate_run  # noqa: PLC0415
  config = cal.parse(user_input.read_toml(root / meta["config"]), meta["config"])
  return config, calibrate_run.read_history(inputs.paths(root, meta)[0])


def calibration_report(root: Path, meta: Mapping) -> str:
  """The candidates table of ``mjx-explorer calibrate``'s report.md (``calibrate_run.report``:
  factor values, D, P_all with the product of the Wilson bounds, per profile successes and
  F_avg, dx_max, CT, ED), recomputed from the committed history.csv and the config that made
  it."""
  from mjx_explorer.study import calibrate_run  # noqa: PLC0415
  config, hist = _calibration(root, meta)
  return _markdown_tables(calibrate_run.report(config, hist, True, int(meta.get("top", 10))))[0]


def calibration_p_all(root: Path, meta: Mapping) -> str:
  """P(Fig. 6) per chosen candidate of a calibration history: starts per profile, each
  profile's successes and P_all with the product of the Wilson 95 % bounds
  (``calibrate_run.p_all_bounds``). ``meta["rows"]``: [candidate, label]."""
  from mjx_explorer.study import calibrate_run  # noqa: PLC0415
  import numpy as np  # noqa: PLC0415
  _, hist = _calibration(root, meta)
  lines = ["| scene | starts per profile | high | low | self-tuning | P_all [product of Wilson bounds] |",
           "|---|---|---|---|---|---|"]
  for cand, label in meta["rows"]:
    i = int(np.flatnonzero(hist["candidate"] == int(cand))[0])
    lo, hi = calibrate_run.p_all_bounds(hist, i)
    succ = [f"{int(hist[f'{p}_k'][i])}/{int(hist[f'{p}_n'][i])}" for p in inputs.PROFILE_ORDER]
    lines.append(f"| {label} | {int(hist['high_n'][i])} | " + " | ".join(succ)
                 + f" | {hist['p_all'][i]:.2f} [{lo:.2f}, {hi:.2f}] |")
  return "\n".join(lines)


def maze_profile_cells(root: Path, meta: Mapping) -> str:
  """Chosen (maze, profile) cells of sweeps' results.csv(.gz) beside the paper's outcome:
  success with its Wilson 95 % interval, aborts, dx_max and F_avg means over the
  successes. ``meta["rows"]``: [label, maze, profile, the paper's outcome]."""
  rows = [r for p in inputs.paths(root, meta) for r in inputs.read_csv(p)]
  lines = ["| experiment | what the paper reports (one trial) | success [95 % CI] | aborts (60 N) | "
           "dx_max of the successes (m) | F_avg of the successes (N) |", "|---|---|---|---|---|---|"]
  for label, maze, prof, paper in meta["rows"]:
    sel = [r for r in rows if r["maze"] == maze
           and inputs.PROFILE_GAINS.get((inputs.num(r["k_max"]), inputs.num(r["k_min"]))) == prof]
    ok = [r for r in sel if r["outcome"] == "success"]
    lines.append(f"| {label} | {paper} | {inputs.rate(len(ok), len(sel))} | "
                 f"{sum(r['outcome'] == 'error' for r in sel)} | "
                 f"{_f(inputs.mean([inputs.num(r['dx_max']) for r in ok]), '.3f')} | "
                 f"{_f(inputs.mean([inputs.num(r['f_avg']) for r in ok]), '.1f')} |")
  return "\n".join(lines)


# ------------------------------------------------------------------ BENCHMARKS.md sections

def _script(name: str):
  """A benchmark driver of the study layer (bench_report, bench_backend_c, bench_stages: the
  code behind scripts/<name>.py), whose report code writes BENCHMARKS.md's ``bench:``
  sections; imported when a section is rendered (bench_stages imports this module)."""
  import importlib  # noqa: PLC0415
  return importlib.import_module(f"mjx_explorer.study.{name}")


def bench_section(root: Path, meta: Mapping) -> str:
  """A whole ``bench:`` section of docs/BENCHMARKS.md (its markers, heading, device, date,
  code, load, command, setup and tables) as the script that measured it writes it, from
  the run's committed ``--json``: scripts/benchmark.py's report (``bench_report.report``
  into an empty file, ``meta["label"]`` its --label) or, with ``meta["bench_script"]`` =
  "bench_backend_c", that script's ``section_text`` (its arguments parsed back from the
  recorded command), or with "bench_stages" that script's ``render``. ``meta["name"]`` is the
  section's key."""
  import argparse  # noqa: PLC0415
  import contextlib  # noqa: PLC0415
  import shlex  # noqa: PLC0415
  import tempfile  # noqa: PLC0415
  data = inputs.read_json(inputs.paths(root, meta)[0])
  report = _script("bench_report")
  report.BUSY_SAMPLES[:] = data.get("busy_before_rounds", [])
  if meta.get("bench_script") == "bench_stages":  # the per-stage table (issue 27 item 1)
    return _script("bench_stages").render(data)
  if meta.get("bench_script") == "bench_backend_c":
    args = _script("bench_backend_c").parse_args(shlex.split(data["command"])[2:])
    args.label = meta["label"]
    return _script("bench_backend_c").section_text(args, data["environment"], data["command"],
                                                   data["rows"])[1]
  with tempfile.TemporaryDirectory() as tmp:
    out = Path(tmp) / "BENCHMARKS.md"
    out.write_text("# Benchmarks\n", encoding="utf-8")
    with contextlib.redirect_stdout(io.StringIO()):
      report.report(argparse.Namespace(**data["args"]), data["environment"], data["command"],
                    data["rows"], data.get("profile"), out, meta["label"], data.get("sizes", []))
    text = read_section(out, meta["name"], "bench")
  if text is None:
    raise ValueError(f"{meta['name']}: the run of {meta['data']} writes no such section")
  return text


def _rate_text(x: float) -> str:
  return _script("bench_report").rate(x)


def bench_programs(root: Path, meta: Mapping) -> str:
  """The programs of one benchmark row side by side (``meta["batch"]`` of a
  scripts/benchmark.py --json): env-steps/s (median round) of the bare full-scene MJX step,
  the full explorer, the windowed explorer and MuJoCo C, each against the bare step and
  against MuJoCo C."""
  data = inputs.read_json(inputs.paths(root, meta)[0])
  r = next(r for r in data["rows"] if r["batch"] == int(meta["batch"]))
  c = r.get("mujoco_c", {}).get("env_steps_per_s")
  progs = [(f"bare MJX step, full scene ({r['n_walls']} slots)", r["bare"]["env_steps_per_s"]),
           (f"full explorer ({r['n_walls']} slots)", r["explorer"]["env_steps_per_s"])]
  if "windowed" in r:
    progs.append((f"windowed explorer ({r['window']} slots, every {r['window_every']} steps)",
                  r["windowed"]["env_steps_per_s"]))
  if c:
    progs.append((f"MuJoCo C, `mujoco.rollout`, open loop ({r['mujoco_c']['nthread']} threads)", c))
  bare = r["bare"]["env_steps_per_s"]
  lines = ["| program | env-steps/s | / bare full-scene MJX | / MuJoCo C |", "|---|---:|---:|---:|"]
  for name, x in progs:
    lines.append(f"| {name} | {_rate_text(x)} | {x / bare:.2f} | {_f(x / c if c else math.nan, '.2f')} |")
  return "\n".join(lines)


def bench_window_sizes(root: Path, meta: Mapping) -> str:
  """The wall window against the maze size from a scripts/benchmark.py --json with
  --maze-sizes: the main row (the scene's wall slots, its mazes cycled) and one row per size
  (maze 1 cut into finer chords), each program timed side by side; the windowed explorer
  against the bare full-scene step by wall time and by CPU time."""
  data = inputs.read_json(inputs.paths(root, meta)[0])
  lines = ["| maze walls (slots of the full scene) | bare full | full explorer | windowed explorer | "
           "windowed / bare full (wall) | windowed / bare full (CPU time) |",
           "|---:|---:|---:|---:|---:|---:|"]
  rows = [(f"{r['n_walls']} slots, {len(data['args']['mazes'])} mazes cycled", r)
          for r in data["rows"] if "windowed" in r]
  rows += [(str(r["maze_walls"]), r) for r in data.get("sizes", [])]
  for label, r in rows:
    b, e, w = r["bare"], r["explorer"], r["windowed"]
    lines.append(f"| {label} | {_rate_text(b['env_steps_per_s'])} | {_rate_text(e['env_steps_per_s'])} | "
                 f"{_rate_text(w['env_steps_per_s'])} | {w['env_steps_per_s'] / b['env_steps_per_s']:.2f} | "
                 f"{w['env_steps_per_cpu_s'] / b['env_steps_per_cpu_s']:.2f} |")
  return "\n".join(lines)


def bench_size_log(root: Path, meta: Mapping) -> str:
  """The rows of scripts/benchmark.py's progress lines for --maze-sizes (``size N walls,
  batch B: bare X, explorer Y, windowed Z, overflow O``, the rates as the script printed
  them) when the run wrote no JSON; the windowed explorer against the bare full step from
  those printed rates."""
  pat = re.compile(r"size\s+(\d+) walls, batch (\d+): bare ([\d.]+) (\w), explorer ([\d.]+) (\w), "
                   r"windowed ([\d.]+) (\w), overflow (\d+)")
  scale = {"k": 1e3, "M": 1e6}
  lines = ["| maze walls | bare full env-steps/s | full explorer | windowed explorer | "
           "windowed / bare full |", "|---:|---:|---:|---:|---:|"]
  for m in pat.finditer(inputs.read_bytes(inputs.paths(root, meta)[0]).decode("utf-8")):
    g = m.groups()
    bare, win = float(g[2]) * scale[g[3]], float(g[6]) * scale[g[7]]
    lines.append(f"| {g[0]} | {g[2]} {g[3]} | {g[4]} {g[5]} | {g[6]} {g[7]} | {win / bare:.2f} |")
  return "\n".join(lines)


def bench_settle(root: Path, meta: Mapping) -> str:
  """Free-space against in-contact timing (scripts/benchmark.py without and with --settle),
  ``meta["data"]`` as ``label=run.json, ...``: per run and batch the active contacts per
  instance at the start of the timed steps, and env-steps per second of CPU time (robust on
  a loaded machine) of the bare full-scene step, the full explorer and the windowed one, with
  their ratios. With ``meta["bytes"]`` true, also XLA's bytes accessed per instance-step of
  the bare step and the explorer (the cost model: exact, unaffected by load)."""
  with_bytes = bool(meta.get("bytes"))
  lines = ["| start of the timed steps | active contacts per instance | batch | bare full-scene MJX | "
           "full explorer | windowed explorer | explorer / bare | windowed / bare | "
           "windowed / full explorer |" + (" XLA KB / step bare / explorer |" if with_bytes else ""),
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|" + ("---:|" if with_bytes else "")]
  for label, path in inputs.labelled(root, meta):
    for r in inputs.read_json(path)["rows"]:
      b, e = r["bare"]["env_steps_per_cpu_s"], r["explorer"]["env_steps_per_cpu_s"]
      w = r["windowed"]["env_steps_per_cpu_s"]
      kb = [r[p]["xla_cost"]["bytes accessed"] / r["batch"] / 1e3 for p in ("bare", "explorer")]
      lines.append(f"| {label} | {r.get('active_contacts', 0.0):.2f} | {r['batch']} | {_rate_text(b)} | "
                   f"{_rate_text(e)} | {_rate_text(w)} (K = {r['window']}) | {e / b:.2f} | "
                   f"{w / b:.2f} | {w / e:.2f} |"
                   + (f" {kb[0]:,.0f} / {kb[1]:,.0f} |" if with_bytes else ""))
  return "\n".join(lines)


def bench_job_log(root: Path, meta: Mapping) -> str:
  """The jobs of a committed scripts/gpu_jobs.sh log (its ``== JOB: rc N in S s`` lines:
  each job's wall time on the device, compile and start-up included), one row per job;
  ``meta["jobs"]`` (optional) keeps only those."""
  pat = re.compile(r"^== (\S+): rc (\d+) in (\d+) s$", re.M)
  keep = meta.get("jobs")
  lines = ["| job | exit status | wall time, compile included (s) |", "|---|---:|---:|"]
  for job, rc, wall in pat.findall(inputs.read_bytes(inputs.paths(root, meta)[0]).decode("utf-8")):
    if keep is None or job in keep:
      lines.append(f"| {job} | {rc} | {wall} |")
  if len(lines) == 2:
    raise ValueError(f"{meta.get('name', meta['data'])}: no '== JOB: rc N in S s' line in {meta['data']}")
  return "\n".join(lines)


def bench_c_summary(root: Path, meta: Mapping) -> str:
  """scripts/bench_backend_c.py's rows in short: per batch the MJX explorer (full scene),
  the MJX explorer with its window, the C-backend explorer and bare MuJoCo C (median rounds),
  and the C backend against both MJX explorers."""
  data = inputs.read_json(inputs.paths(root, meta)[0])
  walls = len({r.get("n_walls") for r in data["rows"]}) > 1  # rows at several wall counts
  lines = [("| walls " if walls else "") + "| batch | MJX explorer (full scene) | MJX explorer, "
           f"window K = {data['rows'][0]['window']} | C-backend explorer | bare MuJoCo C "
           "(`Batch.step`) | C / MJX full | C / MJX window |",
           ("|---:" if walls else "") + "|---:|---:|---:|---:|---:|---:|---:|"]
  for r in data["rows"]:
    t = r["rate"]
    lines.append((f"| {r['n_walls']} " if walls else "")
                 + f"| {r['batch']} | {_rate_text(t['mjx'])} | {_rate_text(t['window'])} | "
                 f"{_rate_text(t['c'])} | {_rate_text(t['bare_c'])} | {t['c'] / t['mjx']:.2f} | "
                 f"{t['c'] / t['window']:.2f} |")
  return "\n".join(lines)


def scene_cost(root: Path, meta: Mapping) -> str:
  """What one MJX step of a sweep's scene holds and costs (docs/bench/beq_seed27/scene_cost.py):
  per scene its contact slots by the bodies that own them, its constraint rows and XLA's cost
  model of one instance's ``mjx.step``; with ``split``, the rollout without the clutter slots
  against the one with them."""
  data = inputs.read_json(inputs.paths(root, meta)[0])
  lines = ["| scene | contact slots | by bodies | constraint rows | nv | XLA KB / step | "
           "Mflop / step |", "|---|---:|---|---:|---:|---:|---:|"]
  for key, label in (("with_clutter_slots", "the sample's (clutter slots)"),
                     ("without_clutter_slots", "without the clutter slots")):
    s = data[key]
    bodies = ", ".join(f"{k} {v}" for k, v in s["by_bodies"].items())
    lines.append(f"| {label} | {s['contact_slots']} | {bodies} | {s['constraint_rows']} | "
                 f"{s['nv']} | {s['kb_per_step']:,.0f} | {s['mflop_per_step']:.2f} |")
  split = data.get("split")
  if split:
    diff = split["max_abs_difference"]
    secs = split["seconds_with_compile"]
    lines += ["", f"The same {len(split['instances'])} non-cluttered instances over 2 s in both "
              f"scenes: outcomes {'equal' if split['outcomes_equal'] else 'differ'}; largest "
              f"differences dx_max {diff['dx_max']:.2g} m, F_avg {diff['f_avg']:.2g} N, "
              f"true peak force {diff['f_peak_true']:.3g} N; {secs['clutter slots']:.0f} "
              f"against {secs['none']:.0f} s, compile included."]
  return "\n".join(lines)


def launch_model(root: Path, meta: Mapping) -> str:
  """The GPU's time ratio (explorer / bare) of each committed benchmark beside the ratio of
  the launched operations of that commit's programs, CPU-compiled
  (docs/bench/launch_model/launch_model.py)."""
  data = inputs.read_json(inputs.paths(root, meta)[0])
  lines = ["| code | card | batch | bare env-steps/s | explorer env-steps/s | explorer / bare, "
           "time | launched ops per step: bare / explorer | bare / explorer, ops |",
           "|---|---|---:|---:|---:|---:|---:|---:|"]
  for r in data["rows"]:
    lines.append(f"| {r['commit']} | {r['device'].replace('NVIDIA ', '')} | {r['batch']} | "
                 f"{_rate_text(r['bare_env_steps_per_s'])} | "
                 f"{_rate_text(r['explorer_env_steps_per_s'])} | {r['time_ratio']:.2f} | "
                 f"{r['ops_bare']} / {r['ops_explorer']} | {r['ops_ratio']:.2f} |")
  return "\n".join(lines)


def backend_diverge(root: Path, meta: Mapping) -> str:
  """One instance on both engines (scripts/backend_diverge.py --json, ``meta["data"]`` as
  ``label=run.json, ...``): each engine's outcome, when the two TCP paths first part by
  0.1 and 1 mm, and the one step from MJX's own states in peg contact (``--mjx-onestep``:
  MuJoCo C's TCP acceleration along the slide minus MJX's, at the scene's iterations)."""
  from mjx_explorer.loop import metrics  # noqa: PLC0415
  outcome = lambda code: metrics.OUTCOMES[int(code)]  # "error": the 60 N abort
  lines = ["| run | MJX outcome | MuJoCo C outcome | paths part by 0.1 mm at (s) | by 1 mm at (s) | "
           "one step, C minus MJX: median (m/s^2) | states over 1e-2 m/s^2 |",
           "|---|---|---|---:|---:|---:|---:|"]
  for label, path in inputs.labelled(root, meta):
    d = inputs.read_json(path)
    one = next(v for k, v in d["mjx_onestep"].items() if k.startswith("c_minus_mjx_it"))
    lines.append(f"| {label} | {outcome(d['mjx_metrics']['outcome'])} | "
                 f"{outcome(d['c_metrics']['outcome'])} | {d['part']['0.0001']:.2f} | "
                 f"{d['part']['0.001']:.2f} | {one['median']:.1e} | "
                 f"{100 * one['frac_over_1e-2']:.0f} % of {d['mjx_onestep']['states']} |")
  return "\n".join(lines)


WHOLE = {"bench-section"}
"""Kinds whose renderer returns the whole marked section (their script's own format)."""


def _fidelity(name: str) -> Callable[[Path, Mapping], str]:
  """A renderer of ``study.fidelity`` (docs/FIDELITY.md's tables), imported when used
  (fidelity imports this module)."""
  def render_fidelity(root: Path, meta: Mapping) -> str:
    from mjx_explorer.study import fidelity  # noqa: PLC0415
    return getattr(fidelity, name)(root, meta)
  render_fidelity.__doc__ = f"``study.fidelity.{name}``."
  return render_fidelity


def _tune_compare(name: str) -> Callable[[Path, Mapping], str]:
  """A renderer of ``study.tune_compare`` (docs/TUNING.md, issue 28), imported when used."""
  def render_tune(root: Path, meta: Mapping) -> str:
    from mjx_explorer.study import tune_compare  # noqa: PLC0415
    return getattr(tune_compare, name)(root, meta)
  render_tune.__doc__ = f"``study.tune_compare.{name}``."
  return render_tune


def _mazes3d(name: str) -> Callable[[Path, Mapping], str]:
  """A renderer of ``study.mazes3d`` (docs/MAZES_3D.md, issue 29), imported when used."""
  def render_mazes3d(root: Path, meta: Mapping) -> str:
    from mjx_explorer.study import mazes3d  # noqa: PLC0415
    return getattr(mazes3d, name)(root, meta)
  render_mazes3d.__doc__ = f"``study.mazes3d.{name}``."
  return render_mazes3d


def _equivalence(name: str) -> Callable[[Path, Mapping], str]:
  """A renderer of ``study.equivalence`` (docs/BENCHMARKS.md, issue 27), imported when used."""
  def render_equivalence(root: Path, meta: Mapping) -> str:
    from mjx_explorer.study import equivalence  # noqa: PLC0415
    return getattr(equivalence, name)(root, meta)
  render_equivalence.__doc__ = f"``study.equivalence.{name}``."
  return render_equivalence


KINDS: dict[str, Callable[[Path, Mapping], str]] = {
    "sweep-maze-profile": sweep_maze_profile,
    "calibration-profiles": calibration_profiles,
    "census-compare": census_compare,
    "census-examples": census_examples,
    "lane-metrics": lane_metrics,
    "census-compare-summary": census_compare_summary,
    "tune-history": tune_history,
    "report-tables": report_tables,
    "calibration-report": calibration_report,
    "calibration-p-all": calibration_p_all,
    "maze-profile-cells": maze_profile_cells,
    "bench-section": bench_section,
    "bench-programs": bench_programs,
    "bench-window-sizes": bench_window_sizes,
    "bench-size-log": bench_size_log,
    "bench-job-log": bench_job_log,
    "bench-settle": bench_settle,
    "bench-c-summary": bench_c_summary,
    "backend-diverge": backend_diverge,
    "scene-cost": scene_cost,
    "launch-model": launch_model,
    "fidelity-candidates": _fidelity("candidates_kind"),
    "fidelity-effects": _fidelity("effects_kind"),
    "sweep-effects": _fidelity("sweep_effects"),
    "fidelity-validation": _fidelity("validation_table"),
    "fidelity-clutter": _fidelity("clutter_table"),
    "fidelity-force-gap": _fidelity("force_gap_kind"),
    "mazes3d-runs": _mazes3d("runs_table"),
    "mazes3d-sweep": _mazes3d("sweep_table"),
    "mazes3d-aborts": _mazes3d("aborts_table"),
    "tune-compare": _tune_compare("compare_kind"),
    "tune-gradient-quality": _tune_compare("quality_kind"),
    "window-equivalence": _equivalence("runs_table"),
    "backend-equivalence": _equivalence("backend_table"),
    "shift-sensitivity": _equivalence("sensitivity_table"),
}


# ------------------------------------------------------------------------------ sections


def provenance_line(meta: Mapping) -> str:
  data = meta["data"] if isinstance(meta["data"], str) else "`, `".join(meta["data"])
  commit = meta["commit"]
  return (f"*Generated by `python {meta.get('script', SCRIPT)}` from `{data}` "
          f"({meta['scale']}; made by `{meta['command']}` at "
          f"{'a commit ' if commit.startswith('not recorded') else 'commit '}{commit}, "
          f"{meta['date']}, {meta['machine']}).*")


def render(meta: Mapping, root: str | Path = ".") -> str:
  """The section of one table from its data (``meta``: module docstring)."""
  kind = KINDS.get(meta["kind"])
  if kind is None:
    raise ValueError(f"{meta['name']}: kind: unknown {meta['kind']!r} (one of {', '.join(KINDS)})")
  if meta["kind"] in WHOLE:
    return kind(Path(root), meta)
  return section(meta["name"], provenance_line(meta), kind(Path(root), meta),
                 meta.get("prefix", PREFIX))


def read_written(meta: Mapping, root: str | Path = ".") -> str | None:
  """The section of ``meta``'s table as its document holds it now (or None)."""
  return read_section(Path(root) / meta["doc"], meta["name"], meta.get("prefix", PREFIX))


def metas(root: str | Path = ".", doc: str | None = None) -> list[dict]:
  """Every generated table's meta (``docs/tables/*.meta.json``), sorted by name; only those
  of document ``doc`` (e.g. "docs/FIDELITY.md") when given."""
  found = [json.loads(p.read_text(encoding="utf-8"))
           for p in sorted((Path(root) / META_DIR).glob("*.meta.json"))]
  return [m for m in found if doc is None or m["doc"] == doc]


def stale(root: str | Path = ".", doc: str | None = None) -> list[str]:
  """Names of the tables whose section differs from what their data give (or is missing)."""
  return [m["name"] for m in metas(root, doc) if read_written(m, root) != render(m, root)]


def write_all(root: str | Path = ".", doc: str | None = None) -> list[str]:
  """Rewrites every table's section (of ``doc`` only when given) from its data."""
  root = Path(root)
  done = []
  for m in metas(root, doc):
    write_section(root / m["doc"], m["name"], render(m, root), m.get("prefix", PREFIX))
    done.append(f"{m['doc']}: {m['name']}")
  return done
