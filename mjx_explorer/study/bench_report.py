"""Tables and markdown sections of ``scripts/benchmark.py``'s measurements.

``report`` prints the throughput table (``table``) and the profile table
(``profile_table``) and, with ``--write``, replaces the run's sections of a markdown file
(``section``, ``write_section``), each headed by the environment it ran in
(``environment``). ``rerender`` renders an earlier ``--json`` without measuring.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
from pathlib import Path
from typing import Sequence

import jax
import mujoco
import numpy as np


MIB = 2.0**20

BUSY_SAMPLES: list[float] = []
"""Busy fraction of the machine seen just before each timed round (other processes' load)."""


def mib(x: float | None) -> str:
  return "-" if x is None else f"{x / MIB:,.1f}" if x < 100 * MIB else f"{x / MIB:,.0f}"


def rate(x: float) -> str:
  return f"{x / 1e6:,.2f} M" if x >= 1e6 else f"{x / 1e3:,.1f} k" if x >= 1e3 else f"{x:,.0f}"


def table(rows: Sequence[dict], gpu: bool) -> str:
  """The main markdown table; ``gpu``: leave out the CPU-time ratio (meaningless there)."""
  head = ("| robot | walls | batch | steps | bare compile (s) | bare env-steps/s "
          "| explorer compile (s) | explorer env-steps/s | explorer / bare "
          "| explorer / bare (CPU time) | XLA buffers bare / explorer (MiB) "
          "| XLA KB / step bare / explorer | peak device mem (MiB) |\n"
          "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
  lines = [head]
  for r in rows:
    b, e = r["bare"], r["explorer"]
    lines.append(
        f"| {r['robot']} | {r['n_walls']} {r['wall_geom']} | {r['batch']} | {r['steps']} "
        f"| {b['compile_s']:.1f} | {rate(b['env_steps_per_s'])} "
        f"| {e['compile_s']:.1f} | {rate(e['env_steps_per_s'])} | {r['ratio']:.2f} "
        f"| {'-' if gpu else format(r['ratio_cpu_time'], '.2f')} "
        f"| {mib(b['xla_bytes'])} / {mib(e['xla_bytes'])} "
        f"| {_kb(b, r['batch'])} / {_kb(e, r['batch'])} | {mib(e['peak_bytes'])} |")
  lines += ["", "XLA KB / step: bytes accessed by one step of the compiled program per "
            "instance (XLA's cost model; exact, unaffected by other load)."]
  d_rows = [r for r in rows if "xla_cost_donated" in r["explorer"]]
  if d_rows:
    lines += ["", "The same programs compiled with their carried state donated (`--donated-cost`; "
              "compiled, not timed): the cost model counts the loop's body once, so without "
              "donation it adds the one copy of the state into the loop, mostly the planner's "
              "position history, to the step.", "",
              "| walls | batch | XLA KB / step, donated: bare | explorer | explorer / bare "
              "| windowed | windowed / bare |", "|---|---:|---:|---:|---:|---:|---:|"]
    for r in d_rows:
      b, e = _kb_value(r["bare"], r["batch"]), _kb_value(r["explorer"], r["batch"])
      w = _kb_value(r.get("windowed", {}), r["batch"])
      lines.append(f"| {r['n_walls']} {r['wall_geom']} | {r['batch']} | {b:,.1f} | {e:,.1f} "
                   f"| {e / b:.3f} | {'-' if w is None else format(w, ',.1f')} "
                   f"| {'-' if w is None else format(w / b, '.3f')} |")
  c_rows = [r for r in rows if "mujoco_c" in r]
  if c_rows:
    lines += ["", "MuJoCo C on the same scene and batch (`mujoco.rollout`, open loop with the "
              "constant gravity-compensation command: no controller, no planner), measured in "
              "the same run:", "",
              "| walls | batch | C threads | MuJoCo C env-steps/s | explorer / MuJoCo C "
              "| bare MJX / MuJoCo C |", "|---|---:|---:|---:|---:|---:|"]
    for r in c_rows:
      c = r["mujoco_c"]["env_steps_per_s"]
      lines.append(f"| {r['n_walls']} {r['wall_geom']} | {r['batch']} "
                   f"| {r['mujoco_c']['nthread']} | {rate(c)} "
                   f"| {r['explorer']['env_steps_per_s'] / c:.2f} "
                   f"| {r['bare']['env_steps_per_s'] / c:.2f} |")
  return "\n".join(lines)


def window_table(rows: Sequence[dict]) -> str:
  """Windowed explorer beside bare full-scene MJX (and MuJoCo C where measured)."""
  rows = [r for r in rows if "windowed" in r]
  if not rows:
    return ""
  lines = ["Wall window, same instances and batch, measured in the same interleaved rounds: "
           "the windowed explorer (`SceneConfig(window=K)`, K wall slots refilled every N "
           "control steps) against the bare MJX step of the full scene (a slot per wall).", "",
           "| walls | window K / every N | batch | windowed explorer env-steps/s "
           "| windowed / bare full | windowed / full explorer | windowed / MuJoCo C "
           "| overflows | windowed compile (s) |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
  for r in rows:
    w = r["windowed"]
    c = r.get("mujoco_c", {}).get("env_steps_per_s")
    lines.append(
        f"| {r['n_walls']} {r['wall_geom']} | {r['window']} / {r['window_every']} "
        f"| {r['batch']} | {rate(w['env_steps_per_s'])} "
        f"| {r['ratio_window']:.2f} "
        f"| {w['env_steps_per_s'] / r['explorer']['env_steps_per_s']:.2f} "
        f"| {'-' if c is None else format(w['env_steps_per_s'] / c, '.2f')} "
        f"| {r['check_window']['overflow']} | {w['compile_s']:.1f} |")
  return "\n".join(lines)


def size_table(rows: Sequence[dict]) -> str:
  """Cost per env-step against the maze's wall count, full scene and windowed."""
  if not rows:
    return ""
  base = rows[0]
  lines = ["Cost against maze size (maze 1 with finer arc chords, `bench_window.size_maze`), "
           "one batch, each row timed side by side (bare full scene, full explorer, windowed "
           "explorer); 'vs first row' is the windowed explorer's time per env-step relative "
           "to the smallest maze's:", "",
           "| maze walls | batch | bare full env-steps/s | full explorer env-steps/s "
           "| windowed explorer env-steps/s | windowed / bare full | windowed / full explorer "
           "| windowed time per step vs first row | overflows |",
           "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for r in rows:
    w, e, b = (r[k]["env_steps_per_s"] for k in ("windowed", "explorer", "bare"))
    lines.append(
        f"| {r['maze_walls']} | {r['batch']} | {rate(b)} | {rate(e)} "
        f"| {rate(w)} | {w / b:.2f} | {w / e:.2f} "
        f"| {base['windowed']['env_steps_per_s'] / w:.2f} | {r['check_window']['overflow']} |")
  return "\n".join(lines)


def _copies(r: dict) -> str:
  c = r.get("history_copies")
  return "-" if c is None else str(c["in_loop"])


def _kb_value(r: dict, batch: int, key: str = "xla_cost_donated") -> float | None:
  """KB per instance-step of XLA's cost model ``r[key]`` (None where it has none)."""
  b = r.get(key, {}).get("bytes accessed")
  return None if b is None else b / batch / 1e3


def _kb(r: dict, batch: int) -> str:
  kb = _kb_value(r, batch, "xla_cost")
  return "-" if kb is None else f"{kb:,.0f}"


def _ops(r: dict) -> str:
  n = r.get("launched_ops")
  return "-" if n is None else str(n)


def profile_table(p: dict) -> str:
  """The profile as markdown: each variant's rate and the time it saves per env-step.

  On CPU the breakdown uses the process's CPU time (robust to other load on a shared
  machine; the wall-time rate is shown beside it); on GPU it uses wall time.
  """
  key, basis = (("best_env_steps_per_s", "wall time") if p.get("on_gpu")
                else ("best_env_steps_per_cpu_s", "CPU time"))
  bare_us = 1e6 / p["bare"][key]
  full_us = 1e6 / p["variants"][0][key]
  gap = full_us - bare_us
  ops = any(r.get("launched_ops") is not None for r in [p["bare"], *p["variants"]])
  lines = [
      f"Explorer variants at batch {p['batch']}, {p['wall_geom']} walls, {p['steps']} steps "
      f"per call, {len(p['bare']['times_s'])} rounds timed interleaved with the bare MJX step "
      f"(bare: {rate(p['bare']['env_steps_per_s'])} env-steps/s wall, median; "
      f"{bare_us:.2f} us of {basis} per env-step, best round). 'vs bare', 'us / env-step' "
      f"and 'saves' use the best round's {basis} (other load only ever adds time); "
      "'saves' is the full explorer's time per env-step minus the variant's, 'share of "
      "gap' divides it by (full - bare). Parts are not additive: XLA fuses across them. "
      "'KB / step' is XLA's cost model of the compiled program (bytes accessed by one loop "
      "iteration, per instance): exact, unaffected by other load. 'copies' counts full "
      "copies of the (B, L, 2) position history inside the step loop of the compiled "
      "program." + (" 'ops / step' counts the operations its loops launch per pass "
                    "(`bench_measure.launched_ops`: kernels on a GPU, thunks on the CPU; each "
                    "loop body once)." if ops else ""),
      "",
      f"| variant | env-steps/s (wall, median) | vs bare | us / env-step | saves (us) "
      "| share of gap | KB / step | copies |" + (" ops / step |" if ops else "")
      + " compile (s) | what is stubbed |",
      "|---|---:|---:|---:|---:|---:|---:|---:|" + ("---:|" if ops else "") + "---:|---|",
      f"| bare MJX step | {rate(p['bare']['env_steps_per_s'])} | 1.00 | {bare_us:.2f} | - | - "
      f"| {_kb(p['bare'], p['batch'])} | {_copies(p['bare'])} |"
      + (f" {_ops(p['bare'])} |" if ops else "") + f" {p['bare']['compile_s']:.1f} "
      "| (a): mjx.step only |"]
  for v in p["variants"]:
    us = 1e6 / v[key]
    base = v is p["variants"][0]
    share = "-" if base or abs(gap) < 1e-12 else f"{(full_us - us) / gap:.0%}"
    saves = "-" if base else f"{full_us - us:.2f}"
    lines.append(f"| {v['variant']} | {rate(v['env_steps_per_s'])} "
                 f"| {bare_us / us:.2f} | {us:.2f} "
                 f"| {saves} | {share} | {_kb(v, p['batch'])} | {_copies(v)} |"
                 + (f" {_ops(v)} |" if ops else "") + f" {v['compile_s']:.1f} "
                 f"| {v['what']} |")
  return "\n".join(lines)


def environment() -> dict:
  dev = jax.devices()[0]
  try:
    cores = len(os.sched_getaffinity(0))
  except AttributeError:
    cores = os.cpu_count()
  return {"device_kind": dev.device_kind, "platform": dev.platform,
          "n_devices": jax.device_count(), "cpu_count": cores,
          "cpu": platform.processor() or platform.machine(),
          "jax": jax.__version__, "jaxlib": _version("jaxlib"), "mujoco": mujoco.__version__,
          "mujoco_mjx": _version("mujoco-mjx"), "python": platform.python_version(),
          "xla_flags": os.environ.get("XLA_FLAGS", ""),
          "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
          "commit": _git_commit()}


def _git_commit() -> str:
  """HEAD of the checkout (read-only git), with the number of locally modified files."""
  import subprocess
  root = Path(__file__).resolve().parents[2]
  try:
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, text=True,
                          capture_output=True, check=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                           cwd=root, text=True, capture_output=True, check=True).stdout
  except (OSError, subprocess.CalledProcessError):
    return "unknown"
  n = len([l for l in dirty.splitlines() if l.strip()])
  return head + (f" + {n} modified file(s)" if n else "")


def load_summary(gpu: bool) -> str:
  """The other processes' share of the CPUs just before the timed rounds."""
  if gpu:
    return "not measured (GPU timings)"
  if not BUSY_SAMPLES:
    return "not measured"
  b = np.asarray(BUSY_SAMPLES)
  return (f"machine busy {np.median(b):.0%} median, {b.max():.0%} max of the CPUs just "
          f"before the {len(b)} timed rounds (other processes; bare and explorer timed "
          "interleaved, so their ratio is less affected than the absolute rates)")


def _version(dist: str) -> str | None:
  try:
    from importlib import metadata
    return metadata.version(dist)
  except Exception:  # noqa: BLE001
    return None


def section(key: str, title: str, env: dict, command: str, setup: str, body: str) -> str:
  """A markdown block between the markers of ``key``: heading, environment, ``body``."""
  dev = (f"{env['device_kind']} ({env['platform']}, {env['n_devices']} device(s)), "
         f"{env['cpu_count']} CPU cores")
  parts = [
      f"<!-- bench:{key} -->",
      f"## {title}",
      "",
      f"- device: {dev}",
      f"- jax {env['jax']}, jaxlib {env['jaxlib']}, mujoco {env['mujoco']}, "
      f"mujoco-mjx {env['mujoco_mjx']}, Python {env['python']}",
      f"- XLA_FLAGS: `{env['xla_flags'] or '(none)'}`",
      f"- date: {env['date']}; code: {env['commit']}",
      f"- background load: {load_summary(env['platform'] != 'cpu')}",
      f"- command: `{command}`",
      f"- setup: {setup}",
      "",
      body,
      f"<!-- /bench:{key} -->",
  ]
  return "\n".join(parts) + "\n"


def write_section(path: Path, key: str, block: str) -> None:
  """Inserts (at the end) or replaces the block of ``key`` in ``path``; keeps the rest."""
  key = re.escape(key)
  text = path.read_text() if path.exists() else "# Benchmarks\n"
  pattern = re.compile(rf"<!-- bench:{key} -->.*?<!-- /bench:{key} -->\n?", re.S)
  if pattern.search(text):
    text = pattern.sub(lambda _: block, text, count=1)
  else:
    text = text.rstrip("\n") + "\n\n" + block
  path.write_text(text)


def report(run: argparse.Namespace, env: dict, command: str, rows: Sequence[dict],
           prof: dict | None, write: Path | None, label: str | None,
           sizes: Sequence[dict] = ()) -> None:
  """Prints the tables and, with ``write``, updates the run's sections of that file."""
  gpu = env["platform"] != "cpu"
  if rows:
    print()
    print(table(rows, gpu))
    print()
    print(window_table(rows))
  if sizes:
    print()
    print(size_table(sizes))
  if prof is not None:
    print()
    print(profile_table(prof))
  if write is None:
    return
  blocks = []
  if rows:
    body = table(rows, gpu)
    if window_table(rows):
      body += "\n\n" + window_table(rows)
    blocks.append((f"{label} / {run.robot}", f"{label}: {run.robot}", body))
  if sizes:
    blocks.append((f"{label} / {run.robot} / maze size",
                   f"{label}: {run.robot}, cost against maze size", size_table(sizes)))
  if prof is not None:
    blocks.append((f"{label} / {run.robot} / profile",
                   f"{label}: {run.robot}, where the explorer's time goes",
                   profile_table(prof)))
  setup = (f"explorer = rollout.advance, planner '{getattr(run, 'planner', 'paper')}', "
           f"self-tuning profile (f_abort 1e6), trace_every 0, one block of {run.steps} "
           f"steps; mazes {', '.join(run.mazes)} cycled over the batch; "
           f"{'perturbed' if run.perturb else 'centred'} starts"
           + (f", settled for {run.settle:g} s of exploration first (timed from contact)"
              if getattr(run, "settle", 0) else "")
           + (f"; the {run.cone} friction cone" if getattr(run, "cone", "pyramidal") != "pyramidal"
              else "")
           + f"; {run.repeats} timed rounds after a warm-up")
  for key, title, body in blocks:
    write_section(write, key, section(key, title, env, command, setup, body))
    print(f"wrote section '{title}' of {write}")


def rerender(args: argparse.Namespace) -> int:
  """``--from-json``: the tables and sections of an earlier run, without measuring."""
  data = json.loads(args.from_json.read_text())
  run = argparse.Namespace(**data["args"])
  BUSY_SAMPLES[:] = data.get("busy_before_rounds", [])
  report(run, data["environment"], data["command"], data["rows"], data["profile"],
         args.write, args.label or run.label, data.get("sizes", []))
  return 0
