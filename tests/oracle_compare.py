"""How a results table is compared with a regression oracle: as text, or to stated tolerances.

The oracles were made with XLA's CPU instruction set capped at ``conftest.ORACLE_ISA``. Under
that cap every host with at least that ISA compiles the same program, so the rows are
compared as text (equal text = bit-equal floats). Under another cap (or on a host below it)
the program rounds differently, and a closed loop through contact amplifies a last-digit
difference: measured on the sweep_small oracle's first 32 rows, AVX2 against SSE4_2 (and
the former AVX-512 oracle against today's AVX2 one, 64 rows), tests/data/regression/README.md:

| quantity | SSE4_2 vs AVX2 (32 rows) | AVX-512 vs AVX2 (64 rows) | tolerance here |
|---|---|---|---|
| outcomes that differ | 1 | 0 | at most ``MAX_OUTCOME_CHANGES`` = 10 % of the rows |
| CT, ED of rows that succeed in both: largest relative difference | 0.36 %, 0.15 % | 0.09 %, 0.04 % | ``RTOL_SUCCESS`` = 1 % |
| F_avg, F_peak, dx_max of rows with the same outcome: median relative difference | 0.26 %, 0.06 %, 0.07 % | < 1e-6 | ``MEDIAN_RTOL`` = 5 % |

Single rows move by up to 37 % (a chaotic abort or timeout), so no per-row bound holds for the
forces; the median does. The tolerance path is what "the same results on another machine"
can mean for this closed loop; the text path is the bit-for-bit oracle.
"""

from __future__ import annotations

import csv
import io

import numpy as np

MAX_OUTCOME_SHARE = 0.10
RTOL_SUCCESS = 0.01
MEDIAN_RTOL = 0.05
SUCCESS_METRICS = ("ct", "ed")
FORCE_METRICS = ("f_avg", "f_peak", "dx_max")


def rows(lines: list[str]) -> list[dict[str, str]]:
  return list(csv.DictReader(io.StringIO("".join(lines))))


def _rel(a: str, b: str) -> float:
  x, y = float(a), float(b)
  return 0.0 if x == y else abs(x - y) / max(abs(x), abs(y))


def differences(before: list[dict[str, str]], after: list[dict[str, str]]) -> list[str]:
  """What breaks the tolerances between two results tables of the same instances (empty
  list: within them). Instance columns must agree exactly: the plan does not depend on the ISA."""
  if len(before) != len(after):
    return [f"{len(after)} rows, the oracle has {len(before)}"]
  out = []
  for b, a in zip(before, after):
    if (b["index"], b["maze"]) != (a["index"], a["maze"]):
      out.append(f"row {b['index']}: instance {a['index']}/{a['maze']}, the oracle's "
                 f"{b['index']}/{b['maze']}")
  changed = [b["index"] for b, a in zip(before, after) if b["outcome"] != a["outcome"]]
  if len(changed) > MAX_OUTCOME_SHARE * len(before):
    out.append(f"{len(changed)} of {len(before)} outcomes changed (rows {', '.join(changed)}; "
               f"at most {MAX_OUTCOME_SHARE:.0%})")
  for b, a in zip(before, after):
    if b["outcome"] == a["outcome"] == "success":
      for k in SUCCESS_METRICS:
        r = _rel(b[k], a[k])
        if r > RTOL_SUCCESS:
          out.append(f"row {b['index']}: {k} {a[k]} vs {b[k]} ({r:.2%} > {RTOL_SUCCESS:.0%})")
  same = [(b, a) for b, a in zip(before, after) if b["outcome"] == a["outcome"]]
  for k in FORCE_METRICS:
    rel = [_rel(b[k], a[k]) for b, a in same if b[k] and a[k]]
    if rel and float(np.median(rel)) > MEDIAN_RTOL:
      out.append(f"{k}: median relative difference {np.median(rel):.2%} > {MEDIAN_RTOL:.0%}")
  return out
