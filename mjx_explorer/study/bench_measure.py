"""Timing for ``scripts/benchmark.py``: compile, warm up, time interleaved rounds, and what
XLA and the machine say (buffer sizes, cost model, history copies, peak memory, other load).
"""

from __future__ import annotations

import re
import statistics
import time
from typing import Callable, Sequence

import jax

from mjx_explorer.study import bench_report


def on_gpu() -> bool:
  return jax.devices()[0].platform != "cpu"


def peak_bytes() -> float | None:
  """The device's peak_bytes_in_use so far (GPU), else None."""
  if not on_gpu():
    return None
  stats = jax.devices()[0].memory_stats() or {}
  return stats.get("peak_bytes_in_use")


def xla_bytes(compiled) -> float | None:
  """Arguments + outputs + temporaries of a compiled program, bytes (None if unknown)."""
  try:
    ma = compiled.memory_analysis()
  except Exception:  # noqa: BLE001 (not every backend implements it)
    return None
  if ma is None:
    return None
  return float(ma.argument_size_in_bytes + ma.output_size_in_bytes + ma.temp_size_in_bytes
               - ma.alias_size_in_bytes)


def busy_fraction(interval: float = 1.0) -> float | None:
  """Fraction of the machine's CPU time spent busy over ``interval`` s (/proc/stat), or None."""
  def read():
    with open("/proc/stat") as f:
      v = [float(x) for x in f.readline().split()[1:]]
    return sum(v), v[3] + v[4]
  try:
    t0, i0 = read()
    time.sleep(interval)
    t1, i1 = read()
  except OSError:
    return None
  return 1.0 - (i1 - i0) / max(t1 - t0, 1e-9)


WAIT_IDLE_S = 0.0
"""``--wait-idle``: before each timed round, wait up to this long for other load to end."""

def wait_idle(threshold: float = 0.15) -> None:
  """Waits (up to WAIT_IDLE_S) until the machine is idle; records the load it saw."""
  if on_gpu():
    return
  deadline = time.monotonic() + WAIT_IDLE_S
  busy = busy_fraction(0.5)
  while busy is not None and busy > threshold and time.monotonic() < deadline:
    busy = busy_fraction(1.0)
  if busy is not None:
    bench_report.BUSY_SAMPLES.append(busy)


def xla_cost(compiled) -> dict:
  """XLA's cost model of one compiled program: flops and bytes accessed (loop bodies once)."""
  try:
    ca = compiled.cost_analysis()
  except Exception:  # noqa: BLE001
    return {}
  if isinstance(ca, (list, tuple)):
    ca = ca[0] if ca else {}
  return {k: float(ca[k]) for k in ("flops", "bytes accessed") if k in (ca or {})}


_HISTORY_COPY = re.compile(r"=\s*f32\[(\d+),(\d+),2\]\{[^}]*\}\s+copy\(")


def hlo_text(compiled) -> str | None:
  """The compiled program's HLO text, or None where the backend gives none."""
  try:
    return compiled.as_text()
  except Exception:  # noqa: BLE001
    return None


def history_copies(compiled) -> dict | None:
  """Full copies of (B, L >= 64, 2) float32 arrays (the planner's position history) in the
  compiled program: ``in_loop`` counts those outside the entry computation, i.e. done
  every step; ``once`` those in the entry computation."""
  text = hlo_text(compiled)
  return None if text is None else history_copies_of(text)


def history_copies_of(text: str) -> dict:
  """``history_copies`` of a compiled program's HLO text."""
  counts, entry = {"in_loop": 0, "once": 0}, False
  for line in text.splitlines():
    if line and not line[0].isspace():
      entry = line.startswith("ENTRY")
    m = _HISTORY_COPY.search(line)
    if m and int(m.group(2)) >= 64:
      counts["once" if entry else "in_loop"] += 1
  return counts


_TRIVIAL_OPS = frozenset({"parameter", "constant", "get-tuple-element", "tuple", "bitcast",
                          "while", "conditional", "call", "after-all"})
_COMPUTATION = re.compile(r"^(?:ENTRY )?%?([\w.\-]+) ")
_INSTRUCTION = re.compile(r"^\s+(?:ROOT )?%?[\w.\-]+ = .+? ([a-z][a-z\-]*)\(")
_LAUNCHING = re.compile(r"(?:body|condition|true_computation|false_computation)=%?([\w.\-]+)")
_BRANCHES = re.compile(r"branch_computations=\{([^}]*)\}")


def launched_ops(compiled) -> int | None:
  """Operations the compiled program launches per pass through its loops: the instructions
  of every loop body, loop condition and branch (each a kernel on a GPU, a thunk on the
  CPU; a fusion counts once), less the bookkeeping ones (parameters, tuples, bitcasts, the
  loops themselves). The entry computation (run once per call) is left out, and each body
  counts once whatever its trip count. Where a step is bound by launches, not by bytes,
  its time follows this count."""
  text = hlo_text(compiled)
  return None if text is None else launched_ops_of(text)


def launched_ops_of(text: str) -> int:
  """``launched_ops`` of a compiled program's HLO text (``compiled.as_text()``)."""
  ops: dict[str, list[str]] = {}
  current, launching = None, set()
  for line in text.splitlines():
    if line and not line[0].isspace() and line.rstrip().endswith("{"):
      header = _COMPUTATION.match(line)
      current = header.group(1) if header else None
      if current is not None:
        ops[current] = []
      continue
    if current is None:
      continue
    launching.update(_LAUNCHING.findall(line))
    for group in _BRANCHES.findall(line):
      launching.update(x.strip().lstrip("%") for x in group.split(","))
    m = _INSTRUCTION.match(line)
    if m:
      ops[current].append(m.group(1))
  return sum(op not in _TRIVIAL_OPS for c in launching for op in ops.get(c, ()))


def compile_program(program: Callable, args: tuple) -> dict:
  """Lowers and compiles; the compile time and the program's XLA buffer sizes."""
  t0 = time.perf_counter()
  compiled = program.lower(*args).compile()
  compile_s = time.perf_counter() - t0
  text = hlo_text(compiled)  # read once for both counts: a whole program's text is large
  return {"compiled": compiled, "args": args, "compile_s": compile_s,
          "xla_bytes": xla_bytes(compiled), "xla_cost": xla_cost(compiled),
          "history_copies": None if text is None else history_copies_of(text),
          "launched_ops": None if text is None else launched_ops_of(text)}


def measure(programs: Sequence[tuple[Callable, tuple]], env_steps: int,
            repeats: int) -> list[dict]:
  """Compiles every program, warms each up once, then times them in interleaved rounds.

  Interleaving (round r times program 0, 1, ... in turn) exposes every program to the
  same background load, so their ratios hold even on a shared machine.
  """
  entries = [compile_program(p, a) for p, a in programs]
  outs = []
  for e in entries:
    outs.append(jax.block_until_ready(e["compiled"](*e["args"])))  # warm-up
    e["peak_bytes"] = peak_bytes()
    e["times_s"], e["cpu_s"] = [], []
  for _ in range(repeats):
    wait_idle()
    for k, e in enumerate(entries):
      c0, t0 = time.process_time(), time.perf_counter()
      outs[k] = jax.block_until_ready(e["compiled"](*e["args"]))
      e["times_s"].append(time.perf_counter() - t0)
      e["cpu_s"].append(time.process_time() - c0)
  results = []
  for e, out in zip(entries, outs):
    median = statistics.median(e["times_s"])
    results.append({"compile_s": e["compile_s"], "times_s": e["times_s"], "median_s": median,
                    "env_steps_per_s": env_steps / median,
                    "best_env_steps_per_s": env_steps / min(e["times_s"]),
                    "cpu_s": e["cpu_s"],
                    "env_steps_per_cpu_s": env_steps / statistics.median(e["cpu_s"]),
                    "best_env_steps_per_cpu_s": env_steps / min(e["cpu_s"]),
                    "xla_bytes": e["xla_bytes"], "xla_cost": e["xla_cost"],
                    "history_copies": e["history_copies"], "launched_ops": e["launched_ops"],
                    "peak_bytes": e["peak_bytes"], "out": out})
  return results
