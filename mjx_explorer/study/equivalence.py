"""Equivalence sweeps: one sweep config run as a reference and as a variant (the wall
window, ``scripts/window_equivalence.py``; the C backend, ``scripts/backend_equivalence.py``),
compared instance by instance against the reference's own sensitivity to a 1 um shift of
every start.

  python scripts/window_equivalence.py examples/window_equivalence_cpu.toml --out runs/weq

Runs the config four times, each an ordinary sweep folder (an interrupted run resumes):
``full`` (window 0), ``window`` (K slots), and ``shift+`` / ``shift-``, the full scene with
every start moved across the channel by +-``--shift`` (1 um: every lateral offset moves by
the same amount, since the sweep draws lateral = lo + u (hi - lo) and both ends move).

Why the shifts: with K below the maze's wall count the solver's sums run over fewer contact
rows, so the two scenes differ by float rounding (with K at least the wall count they are
the same model, bit-identical over the first seconds: tests/test_window.py). Where the peg
grazes a wall at |dist| ~ 1e-8 m, such rounding switches a contact on or off, and the
planner's thresholds can turn that into another outcome: the same happens to the full
scene under a 1 um shift. An instance whose full-scene outcome changes under either shift
is *rounding-sensitive*; the window is held to a smaller perturbation than a 1 um shift.

Pass (exit 0): no refresh overflowed; the window changes no more outcomes than either 1 um
shift does; and over the instances every run completes that are not rounding-sensitive, no
metric differs from the full scene by more than under the shifts (or the tolerances of
``tests/test_window.py``, whichever is larger). The instances the window changes that no
shift changed are listed. Writes OUT/equivalence.md. Beside it the report gives the
route-aware criterion ``passed_routes`` (quantiles and route changes instead of maxima),
registered on 2026-12-25 to be judged on a fresh seed (docs/BENCHMARKS.md); the exit status
stays the criterion above.

The C backend's study (issue 25) runs ``mjx`` (backend "mjx"), ``c`` (backend "c") and
``shift+`` / ``shift-`` (MJX with every start moved by +-``--shift``). MuJoCo C integrates
in float64 and MJX in float32, so the two differ by rounding from the first step; it passes
by the same criterion (``passed``), with MJX as the reference and C as the variant.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from mjx_explorer.user_input import UserError
from mjx_explorer.study import configs, entry, results, sweep

TOLERANCE = {"ct": 0.05, "ed": 0.005, "f_avg": 0.3, "dx_max": 0.003}
"""Largest accepted |full - windowed| per metric (s, m, N, m), over robust instances."""

ROUTE_QUANTILES = (50, 90, 99)
"""Quantiles of |variant - reference| per metric that ``passed_routes`` holds to the shifts'."""

LARGE_CT = (5.0, 10.0, 20.0)
"""Seconds of |CT - full's CT| whose exceedances ``compare`` counts per run (``ct_jumps``;
the documents' table lists them): a changed route (one more pass through a corridor, about
30 s on maze 3) is a jump, not a drift, so the maximum is one instance's route and the count
of such jumps is the comparable measure."""

ROUTE_CT = 10.0
"""s: a CT difference larger than this is a changed route, counted by ``passed_routes``
(one of ``LARGE_CT``)."""

RUNS = ("full", "window", "shift+", "shift-")
"""The window study's four sweep folders."""


def _sorted(table: dict) -> dict:
  order = np.argsort(table["index"])
  return {k: v[order] for k, v in table.items()}


def shift_runs(runs) -> list[str]:
  """The shift runs among ``runs`` (labels starting with ``shift``), in their order."""
  return [r for r in runs if r.startswith("shift")]


def compare(tables: dict[str, dict]) -> dict:
  """Per-instance comparison of the runs' results tables (``results.read_table``):
  ``full``, ``window`` and every ``shift...`` run (two, or the four of ``passed_spread``)."""
  t = {k: _sorted(v) for k, v in tables.items()}
  f = t["full"]
  for k, v in t.items():
    assert np.array_equal(f["index"], v["index"]), f"{k}: the folders hold other instances"
  shifts = shift_runs(t)
  sensitive = np.any([f["outcome"] != t[s]["outcome"] for s in shifts], axis=0)
  differs = f["outcome"] != t["window"]["outcome"]
  complete = np.all([v["outcome"] == "success" for v in t.values()], axis=0) & ~sensitive

  def diffs(other: str) -> dict[str, float]:
    return {m: float(np.max(np.abs(f[m][complete] - t[other][m][complete]), initial=0.0))
            for m in TOLERANCE}

  def quantiles(other: str) -> dict[str, list[float]]:
    return {m: [float(np.percentile(np.abs(f[m][complete] - t[other][m][complete]), q))
                if complete.any() else 0.0 for q in ROUTE_QUANTILES] for m in TOLERANCE}

  def jumps(other: str) -> dict[float, int]:
    d = np.abs(f["ct"][complete] - t[other]["ct"][complete])
    return {x: int(np.sum(d > x)) for x in LARGE_CT}

  ct_jumps = {k: jumps(k) for k in ("window", *shifts)}

  return {"n": int(len(f["index"])),
          "sensitive": [int(i) for i in f["index"][sensitive]],
          "window_differs": [int(i) for i in f["index"][differs]],
          "robust_differs": [int(i) for i in f["index"][differs & ~sensitive]],
          "shifts": shifts,
          "shift_counts": [int(np.sum(f["outcome"] != t[k]["outcome"])) for k in shifts],
          "complete": int(complete.sum()),
          "max_diff": {k: diffs(k) for k in ("window", *shifts)},
          "quantiles": {k: quantiles(k) for k in ("window", *shifts)},
          "ct_jumps": ct_jumps,
          "route_changes": {k: v[ROUTE_CT] for k, v in ct_jumps.items()},
          "overflow": int(np.nansum(t["window"]["window_overflow"])),
          "outcomes": {str(o): int(np.sum(f["outcome"] == o)) for o in np.unique(f["outcome"])}}


def shift_max(cmp: dict, metric: str) -> float:
  """The largest of the shifts' largest differences in ``metric``."""
  return max(cmp["max_diff"][s][metric] for s in cmp["shifts"])


def within(cmp: dict, metric: str) -> bool:
  """The window moved ``metric`` no further than the shifts did, or than its tolerance."""
  return cmp["max_diff"]["window"][metric] <= max(shift_max(cmp, metric), TOLERANCE[metric])


def passed(cmp: dict) -> bool:
  """0 overflows, and the window changes no more outcomes than the gentler 1 um shift, and
  moves no metric further than the shifts do (over the robust instances all complete)."""
  return (cmp["overflow"] == 0 and len(cmp["window_differs"]) <= min(cmp["shift_counts"])
          and all(within(cmp, m) for m in TOLERANCE))


def passed_routes(cmp: dict) -> bool:
  """The route-aware criterion, registered on 2026-12-25 (session 12) after the GPU-scale
  run it was written for had failed ``passed`` on one CT maximum; so it is judged on a fresh
  seed, not on that run. 0 overflows; no more outcomes changed than the gentler shift; per
  metric, each quantile in ``ROUTE_QUANTILES`` of |window - full| over the robust instances
  no larger than the larger shift's (or the tolerance); and no more changed routes (CT moved
  by more than ``ROUTE_CT``) than the gentler shift. It replaces the maxima, which over
  thousands of instances are one route flip each, by the distribution and the route count."""
  q, r, shifts = cmp["quantiles"], cmp["route_changes"], cmp["shifts"]
  quant_ok = all(w <= max(*(q[s][m][i] for s in shifts), TOLERANCE[m])
                 for m in TOLERANCE for i, w in enumerate(q["window"][m]))
  return (cmp["overflow"] == 0 and len(cmp["window_differs"]) <= min(cmp["shift_counts"])
          and quant_ok and r["window"] <= min(r[s] for s in shifts))


SPREAD_SHIFTS = {"shift+": 1.0, "shift-": -1.0, "shift+half": 0.5, "shift-half": -0.5}
"""``passed_spread``'s four probes of the reference's own sensitivity: every start moved
across the channel by these multiples of ``--shift`` (1 um), so no probe is larger than
1 um."""


def passed_spread(cmp: dict) -> bool:
  """The spread criterion, registered on 2026-12-25 (session 15) before the fresh seed 26
  of ``examples/backend_equivalence_panda_elliptic_seed26_cpu.toml`` ran, for the C backend
  (issue 25): the issue's words, "no more outcomes changed than by a 1 um shift of the
  starts; metrics within the shifts' spread", with the shifts' spread probed four times
  (``SPREAD_SHIFTS``: +-1 and +-0.5 um). 0 overflows; the variant changes no more outcomes
  than the most-changing probe; and every metric's largest difference (over the instances
  every run completes and no probe changes) no larger than the largest probe's, or the
  tolerance.

  Why not ``passed``'s "no more than the gentler of two shifts": among three exchangeable
  perturbations that rule fails the variant two times in three (it must be the smallest of
  three counts), so it cannot tell a variant that is as good as a rounding perturbation from
  a worse one. Here an exchangeable variant fails the count at most one time in five (the
  largest of five counts; ties pass) and each metric likewise (the five together more
  often, by how much they correlate), while a systematic
  difference (the pyramidal cone's: 9 outcomes against 2 and 3, F_avg 7 N off; docs/
  BENCHMARKS.md) still fails it."""
  return (cmp["overflow"] == 0 and len(cmp["window_differs"]) <= max(cmp["shift_counts"])
          and all(within(cmp, m) for m in TOLERANCE))


RATE_MARGIN = 2.0
"""``passed_rate``'s margin: the variant may change outcomes at up to twice a probe's rate,
and move a metric's quantile up to twice the probes' mean (or the tolerance)."""
RATE_CONFIDENCE = 0.95
"""``passed_rate``'s one-sided confidence for the rate-ratio bound."""


def rate_bound(changed: int, probe_counts: Sequence[int],
               confidence: float = RATE_CONFIDENCE) -> float:
  """One-sided upper confidence bound on r, the variant's rate of changed outcomes over one
  probe's, from Poisson counts. Given c + S changes in all (c the variant's, S the ``k``
  probes' together), c is Binomial(c + S, r / (r + k)); the Clopper-Pearson upper bound p_u
  of that proportion gives r_u = k p_u / (1 - p_u). 0 where nothing changed at all, inf
  where only the variant changed outcomes."""
  from scipy import stats  # noqa: PLC0415
  k, total = len(probe_counts), changed + sum(probe_counts)
  if total == 0:
    return 0.0
  if changed == total:
    return float("inf")
  p = float(stats.beta.ppf(confidence, changed + 1, total - changed))
  return k * p / (1.0 - p)


def probe_means(cmp: dict, metric: str) -> list[float]:
  """Per quantile of ``ROUTE_QUANTILES``, the probes' mean of |probe - reference|."""
  q = cmp["quantiles"]
  return [float(np.mean([q[s][metric][i] for s in cmp["shifts"]]))
          for i in range(len(ROUTE_QUANTILES))]


def rate_bounds(cmp: dict, metric: str) -> list[float]:
  """Per quantile, what ``passed_rate`` allows the variant: ``RATE_MARGIN`` times the probes'
  mean, or the tolerance."""
  return [max(RATE_MARGIN * v, TOLERANCE[metric]) for v in probe_means(cmp, metric)]


def rate_quantiles_ok(cmp: dict, metric: str) -> bool:
  """Every quantile (``ROUTE_QUANTILES``) of |variant - reference| in ``metric`` within
  ``rate_bounds``."""
  return all(v <= b for v, b in zip(cmp["quantiles"]["window"][metric], rate_bounds(cmp, metric)))


def passed_rate(cmp: dict) -> bool:
  """The rate criterion, registered on 2026-12-25 (session 16) before the GPU-scale sample
  ``examples/backend_equivalence_panda_elliptic_seed27_gpu.toml`` (2048 instances) ran, for
  the C backend (issue 25). The four probes of ``passed_spread`` (``SPREAD_SHIFTS``); 0
  overflows; the 95 % upper bound on the variant's rate of changed outcomes over one
  probe's (``rate_bound``) at most ``RATE_MARGIN``; and per metric every quantile of
  ``ROUTE_QUANTILES`` within ``rate_quantiles_ok``.

  Why: on 48 instances a rank (``passed_spread``: no more changes than the most-changing
  probe) cannot tell a variant as good as rounding from a worse one, and the two fresh seeds
  gave 5 changes in 96 against 1.2 per probe per 48, P about 0.09 under the probes' rate.
  With some 20-50 changes per probe (the 1-2.5 % per probe of seeds 25-26 on 2048), this
  test passes a variant exactly as good as a probe 90-99 % of the time and one that changes
  outcomes twice as often about 5 % of the time (simulated from Poisson counts). The
  quantiles replace the maxima, which over thousands of instances are each one route flip
  (``passed_routes``' reason)."""
  return (has_spread(cmp) and cmp["overflow"] == 0
          and rate_bound(len(cmp["window_differs"]), cmp["shift_counts"]) <= RATE_MARGIN
          and all(rate_quantiles_ok(cmp, m) for m in TOLERANCE))


def rate_rows(cmp: dict) -> str:
  """The rate criterion's metric table: per metric, C's percentiles of |C - MJX| against
  the probes' mean and the bound (``RATE_MARGIN`` x that mean, or the tolerance)."""
  head = " / ".join(f"p{x}" for x in ROUTE_QUANTILES)
  lines = [f"| metric | C backend {head} | the probes' mean {head} | bound {head} | within |",
           "|---|---:|---:|---:|---|"]
  for m in TOLERANCE:
    cells = [" / ".join(f"{v:.3g}" for v in vals)
             for vals in (cmp["quantiles"]["window"][m], probe_means(cmp, m), rate_bounds(cmp, m))]
    lines.append(f"| {m} | " + " | ".join(cells)
                 + f" | {'ok' if rate_quantiles_ok(cmp, m) else 'EXCEEDED'} |")
  return "\n".join(lines)


def rate_verdict(cmp: dict) -> str:
  """The verdict of ``passed_rate`` with its counts and bound (the report's line)."""
  bound = rate_bound(len(cmp["window_differs"]), cmp["shift_counts"])
  return (f"**{'PASS' if passed_rate(cmp) else 'FAIL'}**, the C backend changing "
          f"{len(cmp['window_differs'])} of {cmp['n']} outcomes against the probes' "
          + ", ".join(map(str, cmp["shift_counts"]))
          + f"; the rate ratio's {RATE_CONFIDENCE:.0%} upper bound {bound:.3g} (margin "
          f"{RATE_MARGIN:g}); metrics with a quantile beyond {RATE_MARGIN:g}x the probes' "
          "mean and the tolerance: "
          + (", ".join(m for m in TOLERANCE if not rate_quantiles_ok(cmp, m)) or "none"))


def metric_rows(cmp: dict) -> str:
  """The report's table rows: per metric, the variant's largest difference, the shifts',
  the tolerance and whether the variant stays within them (also the C backend's report)."""
  d = cmp["max_diff"]
  return "\n".join(
      f"| {m} | {d['window'][m]:.3g} | {shift_max(cmp, m):.3g} | "
      f"{TOLERANCE[m]:g} | {'ok' if within(cmp, m) else 'EXCEEDED'} |"
      for m in TOLERANCE)


def window_report(cfg, k: int, every: int, shift: float, cmp: dict, seconds: dict) -> str:
  rows = metric_rows(cmp)
  return (
      f"# Window equivalence: {cfg.source}\n\n"
      f"{cmp['n']} instances ({cfg.robot}, mazes {', '.join(cfg.mazes)}), full scene against "
      f"a {k}-slot window refreshed every {every} steps, and the full scene with every start "
      f"shifted by +-{shift * 1e6:g} um. Outcomes of the full scene: {cmp['outcomes']}.\n\n"
      f"- Window overflows: {cmp['overflow']}.\n"
      f"- Rounding-sensitive instances (the full scene's outcome changes under a shift): "
      f"{len(cmp['sensitive'])} {cmp['sensitive'] or ''}.\n"
      f"- The window's outcome differs on {len(cmp['window_differs'])} instances "
      f"{cmp['window_differs'] or ''}; on instances that are not rounding-sensitive: "
      f"{len(cmp['robust_differs'])} {cmp['robust_differs'] or ''}.\n"
      f"- Outcomes changed by the window: {len(cmp['window_differs'])} of {cmp['n']}; by "
      f"the +1 um shift: {cmp['shift_counts'][0]}; by the -1 um shift: "
      f"{cmp['shift_counts'][1]}.\n"
      f"- **{'PASS' if passed(cmp) else 'FAIL'}** (0 overflows, no more outcomes changed "
      "than by either shift, no metric moved further than by the shifts or the tolerance).\n"
      f"- Route-aware criterion (`passed_routes`, registered 2026-12-25 for a fresh seed): "
      f"**{'PASS' if passed_routes(cmp) else 'FAIL'}**; CT changes over {ROUTE_CT:g} s: window "
      f"{cmp['route_changes']['window']}, +1 um {cmp['route_changes']['shift+']}, -1 um "
      f"{cmp['route_changes']['shift-']}.\n"
      f"- Wall time (compile included): " +
      ", ".join(f"{r} {seconds[r]:.0f} s" if r in seconds else f"{r} (an earlier call)"
                for r in RUNS) + ".\n\n"
      f"Largest difference from the full scene over the {cmp['complete']} robust instances "
      "every run completes:\n\n"
      "| metric | window | 1 um shift | tolerance | window within shift or tolerance |\n"
      "|---|---:|---:|---:|---|\n"
      + rows + "\n")


BACKEND_RUNS = ("mjx", "c", "shift+", "shift-")
"""The C backend study's four sweep folders (``--spread``: also ``shift+half``,
``shift-half``, the six of ``passed_spread``)."""


def backend_runs(spread: bool) -> tuple[str, ...]:
  """The C backend study's sweep folders, by criterion."""
  return ("mjx", "c", *SPREAD_SHIFTS) if spread else BACKEND_RUNS


def backend_compare(tables: dict) -> dict:
  """``compare`` (the wall window's) with MJX as its reference and C as its variant."""
  return compare({"full": tables["mjx"], "window": tables["c"],
                  **{s: tables[s] for s in shift_runs(tables)}})


def has_spread(cmp: dict) -> bool:
  """Whether ``cmp`` compared the four probes of ``passed_spread``."""
  return set(SPREAD_SHIFTS) <= set(cmp["shifts"])


def spread_verdict(cmp: dict) -> str:
  """The verdict of ``passed_spread`` with its counts and the metrics beyond the probes (the
  report's line and the documents' table)."""
  return (f"**{'PASS' if passed_spread(cmp) else 'FAIL'}**, the C backend changing "
          f"{len(cmp['window_differs'])} outcomes against the probes' "
          + ", ".join(map(str, cmp["shift_counts"]))
          + "; metrics beyond the probes' largest and the tolerance: "
          + (", ".join(m for m in TOLERANCE if not within(cmp, m)) or "none"))


def backend_report(cfg, shift: float, cmp: dict, seconds: dict, command: str) -> str:
  rows = metric_rows(cmp)
  spread = has_spread(cmp)
  probes = (", ".join(f"{SPREAD_SHIFTS[s] * shift * 1e6:+g}" for s in cmp["shifts"])
            + " um" if spread else f"+-{shift * 1e6:g} um")
  return (
      f"# C backend equivalence: {cfg.source}\n\n"
      f"`{command}`\n\n"
      f"{cmp['n']} instances ({cfg.robot}, mazes {', '.join(cfg.mazes)}), MJX against the C "
      f"backend (MuJoCo C physics, the same JAX controller and planner), and MJX with every "
      f"start shifted by {probes}. Outcomes on MJX: {cmp['outcomes']}.\n\n"
      f"- Rounding-sensitive instances (MJX's outcome changes under a shift): "
      f"{len(cmp['sensitive'])} {cmp['sensitive'] or ''}.\n"
      f"- The C backend's outcome differs on {len(cmp['window_differs'])} instances "
      f"{cmp['window_differs'] or ''}; on instances that are not rounding-sensitive: "
      f"{len(cmp['robust_differs'])} {cmp['robust_differs'] or ''}.\n"
      f"- Outcomes changed by the C backend: {len(cmp['window_differs'])} of {cmp['n']}; by "
      f"the +1 um shift: {cmp['shift_counts'][0]}; by the -1 um shift: "
      f"{cmp['shift_counts'][1]}.\n"
      f"- **{'PASS' if passed(cmp) else 'FAIL'}** (no more outcomes changed than by "
      "either shift, no metric moved further than by the shifts or the tolerance).\n"
      + (f"- Spread criterion (`passed_spread`, registered 2026-12-25 before seed 26 ran; "
         f"probes {', '.join(cmp['shifts'])}): {spread_verdict(cmp)}.\n" if spread else "")
      + (f"- Rate criterion (`passed_rate`, registered 2026-12-25 before seed 27 ran): "
         f"{rate_verdict(cmp)}.\n" if spread else "") +
      f"- Wall time (compile included): " +
      ", ".join(f"{r} {v:.0f} s" for r, v in seconds.items()) + ".\n\n"
      f"Largest difference from MJX over the {cmp['complete']} robust instances every run "
      "completes:\n\n"
      "| metric | C backend | 1 um shift | tolerance | C within shift or tolerance |\n"
      "|---|---:|---:|---:|---|\n"
      + rows + "\n")


def run_variants(variants: dict, runs: Sequence[str], out: Path, instances: int) -> dict:
  """Each variant config as an ordinary sweep folder ``out/<label>`` (an interrupted one
  resumes); returns the wall time of each, s (compile included)."""
  seconds = {}
  for label in runs:
    t0 = time.time()
    print(f"{label}: {instances} instances", flush=True)
    sweep.run(variants[label], out / label, quiet=True)
    seconds[label] = time.time() - t0
    print(f"  {seconds[label]:.0f} s", flush=True)
  return seconds


def shifted(base, shift: float, multiples: dict | None = None, **fields) -> dict:
  """The start-shifted full-scene variants of ``base``: every lateral offset moved by
  ``shift`` times each of ``multiples`` (label -> factor; default ``shift+`` 1, ``shift-``
  -1)."""
  lo, hi = base.lateral
  multiples = multiples or {"shift+": 1.0, "shift-": -1.0}
  return {label: dataclasses.replace(base, window=0, lateral=(lo + m * shift, hi + m * shift),
                                     **fields)
          for label, m in multiples.items()}


def chunked(variants: dict, chunk: int) -> dict:
  """``variants`` with ``chunk`` instances per compiled batch (``--chunk``): an execution
  detail, since an instance's draws do not depend on the chunking
  (``tests/test_sweep.py::test_instances_do_not_depend_on_chunking``), so a GPU call can
  finish a chunk within its time limit. Folders run with one chunk resume only with it.

  Raises:
    UserError: ``--chunk: give a positive count``.
  """
  if chunk < 1:
    raise UserError("--chunk: give a positive count")
  return {k: dataclasses.replace(v, chunk=min(chunk, v.instances)) for k, v in variants.items()}


def chosen_runs(asked: Sequence[str] | None, known: Sequence[str]) -> list[str]:
  """The runs ``--runs`` asks for, in ``known``'s order (all of them when not given).

  Raises:
    UserError: ``--runs: 'x' is not one of ...``.
  """
  unknown = sorted(set(asked or ()) - set(known))
  if unknown:
    raise UserError(f"--runs: {unknown[0]!r} is not one of {', '.join(known)}")
  return [r for r in known if not asked or r in asked]


def all_complete(out: Path, runs: Sequence[str]) -> bool:
  """Whether every run's sweep folder under ``out`` is complete (its summary.json is written
  once it is); if not, says which are missing."""
  missing = [r for r in runs if not (out / r / "summary.json").exists()]
  if missing:
    print(f"not compared yet: {', '.join(missing)} not run (run them with --runs)")
  return not missing


def cmd_window(args) -> int:
  if args.window < 1 or args.window_every < 1:
    flag = "--window" if args.window < 1 else "--window-every"
    raise UserError(f"{flag}: give a positive count")
  runs = chosen_runs(args.runs, RUNS)
  base = configs.load_sweep(args.config)
  out = Path(args.out)
  variants = {
      "full": dataclasses.replace(base, window=0),
      "window": dataclasses.replace(base, window=args.window, window_every=args.window_every),
      **shifted(base, args.shift),
  }
  seconds = run_variants(variants, runs, out, base.instances)
  if not all_complete(out, RUNS):
    return 0
  cmp = compare({r: results.read_table(out / r / "results.csv") for r in RUNS})
  text = window_report(base, args.window, args.window_every, args.shift, cmp, seconds)
  (out / "equivalence.md").write_text(text)
  print(text)
  return 0 if passed(cmp) else 1


def cmd_backend(args) -> int:
  args.spread = args.spread or args.rate
  known = backend_runs(args.spread)
  runs = chosen_runs(args.runs, known)
  base = configs.load_sweep(args.config)
  out = Path(args.out)
  variants = {
      "mjx": dataclasses.replace(base, window=0, backend="mjx"),
      "c": dataclasses.replace(base, window=0, backend="c"),
      **shifted(base, args.shift, SPREAD_SHIFTS if args.spread else None, backend="mjx"),
  }
  if args.chunk is not None:
    variants = chunked(variants, args.chunk)
  together = [r for r in runs if r != "c"] if args.together else []
  seconds = run_variants(variants, [r for r in runs if r not in together], out, base.instances)
  if together:
    t0 = time.time()
    print(f"{', '.join(together)} together: {len(together)} x {base.instances} instances",
          flush=True)
    sweep.run_together({r: variants[r] for r in together}, {r: out / r for r in together},
                       quiet=False)
    seconds[" + ".join(together) + " (one batch)"] = time.time() - t0
    print(f"  {time.time() - t0:.0f} s", flush=True)
  if not all_complete(out, known):
    return 0
  cmp = backend_compare({r: results.read_table(out / r / "results.csv") for r in known})
  text = backend_report(base, args.shift, cmp, seconds, args.command)
  (out / "equivalence.md").write_text(text)
  print(text)
  verdict = passed_rate if args.rate else passed_spread if args.spread else passed
  return 0 if verdict(cmp) else 1


def window_parser(prog: str = "window_equivalence.py") -> entry.Parser:
  """The flags of ``scripts/window_equivalence.py``."""
  p = entry.parser(prog, "The wall window's equivalence sweep: the full scene against a "
                         "K-slot window, held to the full scene's own 1 um sensitivity.")
  p.add_argument("config")
  p.add_argument("--out", default="runs/window_equivalence")
  p.add_argument("--window", type=int, default=8)
  p.add_argument("--window-every", type=int, default=20)
  p.add_argument("--shift", type=float, default=1e-6, help="start shift of the floor runs, m")
  p.add_argument("--runs", nargs="+", default=None, metavar="RUN",
                 help="run only these of full, window, shift+, shift- (a GPU call at a time); "
                      "the comparison is written once all four folders are complete")
  p.set_defaults(func=cmd_window)
  return p


def backend_parser(prog: str = "backend_equivalence.py") -> entry.Parser:
  """The flags of ``scripts/backend_equivalence.py``."""
  p = entry.parser(prog, "The C backend's equivalence sweep (issue 25): MJX against MuJoCo C, "
                         "held to MJX's own 1 um sensitivity.")
  p.add_argument("config")
  p.add_argument("--out", default="runs/backend_equivalence")
  p.add_argument("--shift", type=float, default=1e-6, help="start shift of the MJX runs, m")
  p.add_argument("--spread", action="store_true",
                 help="judge by passed_spread: four probes (shift+, shift-, shift+half, "
                      "shift-half: +-1 and +-0.5 x --shift), the exit status its verdict")
  p.add_argument("--rate", action="store_true",
                 help="judge by passed_rate (the four probes of --spread, a bound on C's rate "
                      "of changed outcomes against theirs), the exit status its verdict")
  p.add_argument("--together", action="store_true",
                 help="run the MJX runs asked for as one batch (sweep.run_together: a GPU "
                      "call for all of them); C on its own")
  p.add_argument("--chunk", type=int, default=None, metavar="N",
                 help="instances per compiled batch of the runs run now (default: the "
                      "config's); the instances do not depend on it, a folder resumes only "
                      "with the chunk it was started with")
  p.add_argument("--runs", nargs="+", default=None, metavar="RUN",
                 help="run only these of mjx, c, shift+, shift- (with --spread also "
                      "shift+half, shift-half; two processes on two cores, or a GPU call at "
                      "a time); the comparison is written once every folder is complete")
  p.set_defaults(func=cmd_backend)
  return p


def window_main(argv: Sequence[str] | None = None, prog: str = "window_equivalence.py") -> int:
  return entry.main(window_parser(prog), argv)


def backend_main(argv: Sequence[str] | None = None, prog: str = "backend_equivalence.py") -> int:
  argv = list(sys.argv[1:] if argv is None else argv)
  ap = backend_parser(prog)
  ap.set_defaults(command=f"python scripts/backend_equivalence.py {' '.join(argv)}")
  return entry.main(ap, argv)


# ------------------------------------------------------------------ the documents' table


def _tables_of(root: Path, meta, pair: tuple[str, str], kind: str) -> tuple[dict, list[str]]:
  """(results tables by run, the shifts given) of a documents' table, ``meta["data"]`` as
  ``<reference>=..., <variant>=..., shift+=..., shift-=...`` (``pair``: the reference and
  the variant). Where one shift is missing, the other stands in for both in the tables.

  Raises:
    ValueError: ``<name>: data: give <reference>=, <variant>= and shift+= or shift-= ...``.
  """
  from mjx_explorer.study import table_inputs  # noqa: PLC0415
  paths = dict(table_inputs.labelled(root, meta))
  shifts = [r for r in SPREAD_SHIFTS if r in paths]  # shift+, shift- first
  if any(r not in paths for r in pair) or not {"shift+", "shift-"} & set(shifts):
    raise ValueError(f"{meta.get('name', kind)}: data: give {pair[0]}=, {pair[1]}= and "
                     "shift+= or shift-= (results.csv or .csv.gz)")
  tables = {r: results.read_table(paths[r]) for r in (*pair, *shifts)}
  if len(shifts) == 1:  # the other shift's folder is missing: this one stands in for both
    tables["shift+" if shifts == ["shift-"] else "shift-"] = tables[shifts[0]]
  return tables, shifts


def outcome_rows(t: dict, runs: Sequence[str], ref: str, ref_name: str) -> list[str]:
  """A documents' table of each run's outcome counts and of the outcomes it changes against
  run ``ref`` (named ``ref_name`` in the header); ``t``: the runs' sorted results tables."""
  names = sorted({str(o) for v in t.values() for o in v["outcome"]})
  lines = ["| run | " + " | ".join(names) + f" | outcomes changed against {ref_name} |",
           "|---|" + "---:|" * (len(names) + 1)]
  for r in runs:
    counts = " | ".join(str(int(np.sum(t[r]["outcome"] == o))) for o in names)
    changed = "-" if r == ref else str(int(np.sum(t[r]["outcome"] != t[ref]["outcome"])))
    lines.append(f"| {r} | {counts} | {changed} |")
  return lines


def backend_table(root: Path, meta) -> str:
  """docs/BENCHMARKS.md's table of the C backend's equivalence sweep from its committed
  results.csv(.gz), ``meta["data"]`` as ``mjx=..., c=..., shift+=..., shift-=...`` (where one
  shift is missing, ``meta["missing"]`` says why, the other stands in for both; with
  ``shift+half=..., shift-half=...`` too, the four probes of ``passed_spread``): each run's
  outcomes, the outcomes changed against MJX, the largest metric differences over the
  robust instances against the shifts' (``metric_rows``), and the verdict of ``passed``
  (and of ``passed_spread`` where the four probes are given)."""
  tables, shifts = _tables_of(root, meta, ("mjx", "c"), "backend-equivalence")
  runs = ["mjx", "c", *shifts]
  cmp = backend_compare(tables)
  t = {k: _sorted(v) for k, v in tables.items()}
  lines = outcome_rows(t, runs, "mjx", "MJX")
  lines += ["", f"Rounding-sensitive instances (MJX's outcome changes under a shift): "
            f"{len(cmp['sensitive'])}; the C backend changes {len(cmp['window_differs'])}, "
            f"{len(cmp['robust_differs'])} of them on instances no shift changes.", "",
            f"Largest difference from MJX over the {cmp['complete']} instances every run "
            "completes and no shift changes:", "",
            ("| metric | C backend | largest of the four probes | tolerance | C within the "
             "probes or tolerance |" if has_spread(cmp) else
             "| metric | C backend | 1 um shift | tolerance | C within shift or tolerance |"),
            "|---|---:|---:|---:|---|", metric_rows(cmp), "",
            f"The criterion (`study.equivalence.passed`, the wall window's): "
            f"**{'PASS' if passed(cmp) else 'FAIL'}**"
            + (f", with {shifts[0]} standing in for both shifts "
               f"({meta.get('missing', 'the other is missing')})" if len(shifts) == 1 else "")
            + "."]
  rate = meta.get("criterion") == "rate"
  if has_spread(cmp):
    lines[-1] += (" The spread criterion (`study.equivalence.passed_spread`, registered "
                  "2026-12-25 before seed 26 ran"
                  + ("" if rate else "; the verdict for this sample") + f"): {spread_verdict(cmp)}.")
  if rate:
    lines += ["", f"The rate criterion's metrics, over the {cmp['complete']} instances every "
              "run completes and no probe changes:", "", rate_rows(cmp), "",
              "The rate criterion (`study.equivalence.passed_rate`, registered 2026-12-25 "
              f"before seed 27 ran; the verdict for this sample): {rate_verdict(cmp)}."]
  return "\n".join(lines)


QUANTILES = (50, 90, 99, 100)
"""The quantiles of |run - full| the documents' table lists (100: the criterion's maximum)."""


def runs_table(root: Path, meta) -> str:
  """docs/BENCHMARKS.md's table of a window equivalence sweep from its committed
  results.csv(.gz), ``meta["data"]`` as ``full=..., window=..., shift-=...[, shift+=...]``.

  Where one shift's folder is missing (``meta["missing"]`` says why), the other stands in for
  both in ``compare`` and ``passed``, and the verdict says so. Besides the criterion's
  maxima, per metric the quantiles of |run - full| over the instances every run completes
  and no shift changes, for the window and for each shift, and the fraction over the
  tolerance: the maximum of a heavy tail over thousands of instances is one instance; and per
  run the count of CT changes larger than ``LARGE_CT`` (route changes, not drift)."""
  tables, shifts = _tables_of(root, meta, ("full", "window"), "window-equivalence")
  stand_in = len(shifts) == 1
  cmp = compare(tables)
  t = {k: _sorted(v) for k, v in tables.items()}
  f = t["full"]
  sens = np.zeros(cmp["n"], bool)
  for s in shifts:
    sens |= f["outcome"] != t[s]["outcome"]
  done = np.all([t[k]["outcome"] == "success" for k in ["full", "window", *shifts]], axis=0) & ~sens
  lines = [
      f"| run | outcomes changed against the full scene (of {cmp['n']}) |",
      "|---|---:|",
      f"| window | {len(cmp['window_differs'])} ({len(cmp['robust_differs'])} on instances no "
      f"shift changes; {cmp['overflow']} overflows) |"]
  lines += [f"| {s} 1 um | {int(np.sum(f['outcome'] != t[s]['outcome']))} |" for s in shifts]
  q = " / ".join(f"p{x}" if x < 100 else "max" for x in QUANTILES)
  lines += ["", f"| metric | tolerance | window: abs. difference {q} | over tolerance |"
            + "".join(f" {s}: abs. difference {q} | over tolerance |" for s in shifts),
            "|---|---:|---:|---:|" + "---:|---:|" * len(shifts)]
  for m, tol in TOLERANCE.items():
    cells = []
    for run in ["window", *shifts]:
      d = np.abs(f[m] - t[run][m])[done]
      cells.append(" / ".join(f"{v:.3g}" for v in np.percentile(d, QUANTILES)))
      cells.append(f"{np.mean(d > tol):.1%}".replace("%", " %"))
    lines.append(f"| {m} | {tol:g} | " + " | ".join(cells) + " |")
  lines += ["", "| run | " + " | ".join(f"instances with abs. CT difference > {x:g} s" for x in LARGE_CT)
            + " |", "|---|" + "---:|" * len(LARGE_CT)]
  for run in ["window", *shifts]:
    lines.append(f"| {run} | " + " | ".join(str(cmp["ct_jumps"][run][x]) for x in LARGE_CT) + " |")
  verdict = "PASS" if passed(cmp) else "FAIL"
  fails = ([f"{cmp['overflow']} overflows"] if cmp["overflow"] else []) + (
      ["the outcomes changed"] if len(cmp["window_differs"]) > min(cmp["shift_counts"]) else []) + (
      [f"the maximum of {m}" for m in TOLERANCE if not within(cmp, m)])
  lines += ["", f"Over {int(done.sum())} instances every run completes and no shift changes. "
            f"The criterion (module docstring of `study.equivalence`): **{verdict}**"
            + (f" on {', '.join(fails)}" if fails else "")
            + (f", with {shifts[0]} standing in for both shifts ({meta.get('missing', 'the other is missing')})"
               if stand_in else "") + ". The route-aware criterion (`passed_routes`, registered "
            f"2026-12-25 for a fresh seed, so no evidence on data it was written after): "
            f"**{'PASS' if passed_routes(cmp) else 'FAIL'}**."]
  return "\n".join(lines)


def sensitivity_table(root: Path, meta) -> str:
  """docs/BENCHMARKS.md's table of one engine's own sensitivity to the start shifts (a
  description, not a criterion): ``meta["data"]`` as ``ref=..., <shift>=...`` (results
  .csv(.gz) of one sample, the shift runs that sample with every start moved). Per run its
  outcomes and the outcomes changed against ``ref``; the instances any shift changes, as a
  rate with its Wilson 95 % interval, in all and per maze family (``gen:<seed>`` as
  ``gen``)."""
  from mjx_explorer.study import stats, table_inputs  # noqa: PLC0415
  paths = dict(table_inputs.labelled(root, meta))
  shifts = [r for r in paths if r.startswith("shift")]
  if "ref" not in paths or not shifts:
    raise ValueError(f"{meta.get('name', 'sensitivity')}: data: give ref= and shift...= "
                     "(results.csv or .csv.gz)")
  t = {r: _sorted(results.read_table(paths[r])) for r in ("ref", *shifts)}
  ref = t["ref"]
  for r in shifts:
    if not np.array_equal(ref["index"], t[r]["index"]):
      raise ValueError(f"{meta.get('name', 'sensitivity')}: data: {r} holds other instances")
  lines = outcome_rows(t, ["ref", *shifts], "ref", "ref")
  changed = np.any([ref["outcome"] != t[r]["outcome"] for r in shifts], axis=0)
  family = np.array([str(m).split(":")[0] for m in ref["maze"]])

  def rate(mask) -> str:
    k, n = int(np.sum(changed & mask)), int(np.sum(mask))
    lo, hi = stats.wilson(k, n)
    return f"{k} of {n} | {k / max(n, 1):.1%} ({lo:.1%}-{hi:.1%})".replace("%", " %")

  lines += ["", "| maze | instances any shift changes | rate (Wilson 95 %) |", "|---|---:|---:|"]
  lines += [f"| {f} | {rate(family == f)} |" for f in dict.fromkeys(family)]
  lines.append(f"| all | {rate(np.ones_like(changed))} |")
  return "\n".join(lines)
