"""The failure census: cases, their failure classes (from a trace) and the census tables.

A *case* is one instance (maze, start lateral offset and heading, contact friction, noise
seed) with its parameters (stiffness profile, ``noise_std``) and planner variant (0 paper, 1
robust), and its own time limit (``instances.time_limit``: three times the optimal
completion time, at least 30 s). ``classify`` names the failure of a case from its trace
(every ``trace_every``-th control step: position, force estimate, FSM mode) and metrics;
``study/census_run.py`` runs the cases (its command line: ``viz/census.py``, entry point
``scripts/census.py``).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.planning.modes import BOUNCE, ERROR
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import stats
from mjx_explorer.world import catalog
from mjx_explorer.world import maze as maze_lib
from mjx_explorer.world import scene as scene_lib

SHIPPED = ("l_corner", "maze1", "maze2", "maze3")
TRACE_KEYS = ("t", "x", "x_des", "f_est", "f_true", "mode", "u1")
PROFILES = tuple(params_lib.PROFILES)


@dataclasses.dataclass(frozen=True)
class Case:
  """One replayable run: an ``instances_lib.Instance`` plus parameters and planner variant."""

  maze: str
  lateral: float = 0.0       # m
  heading: float = 0.0       # deg
  friction: float = 0.45     # sliding friction of every contact pair
  seed: int = 0              # sensor-noise PRNG seed
  profile: str = "self-tuning"
  noise_std: float = 0.05    # N (floating peg: force noise per axis before the low-pass)
  variant: int = 0           # 0 paper, 1 robust

  def instance(self) -> instances_lib.Instance:
    return instances_lib.Instance(self.maze, self.lateral, self.heading, seed=self.seed,
                                  friction=self.friction)

  def params(self) -> params_lib.Params:
    return params_lib.make(self.profile, noise_std=self.noise_std, variant=float(self.variant))

  def limit(self) -> float:
    return instances_lib.time_limit(catalog.geometry(self.maze).length,
                                    float(params_lib.Params().v_explore))

  def planned(self, index: int) -> instances_lib.Planned:
    """The case as a study instance with its own time limit."""
    return instances_lib.Planned(index, self.instance(),
                                 tuple(params_lib.to_dict(self.params()).items()),
                                 limit=self.limit())


def family(spec: str) -> str:
  """Maze family: the shipped name, or ``gen-corner`` / ``gen-smooth`` (no L corner)."""
  if not spec.startswith("gen:"):
    return spec
  kinds = {s.kind for s in catalog.generate(int(spec[4:])).segments}
  return "gen-corner" if "corner" in kinds else "gen-smooth"


def case_key(case: dict) -> str:
  """A case's identity in a results file (its fields as sorted JSON)."""
  return json.dumps(case, sort_keys=True)


def degenerate(case: Case) -> bool:
  """Whether the start already counts as past the exit (a generated U-turn whose exit lies
  beside its entry, within the 4 half-widths of the success test): such an instance
  "succeeds" at t = 0 and is left out of the comparison."""
  geom = catalog.geometry(case.maze)
  x0, _ = scene_lib.start_pose(geom, case.lateral, case.heading)
  return bool(maze_lib.is_past_exit(geom, x0[:2]))


def sample_cases(rng: np.random.Generator, mazes: list[str], profiles=PROFILES,
                 seed_base: int = 0) -> list[Case]:
  """One randomised case per (maze, profile): start +-8 mm / +-6 deg, noise 0.05-0.3 N,
  friction 0.3-0.6, a distinct noise seed."""
  cases = []
  for maze in mazes:
    for profile in profiles:
      cases.append(Case(
          maze=maze, lateral=float(rng.uniform(-0.008, 0.008)),
          heading=float(rng.uniform(-6.0, 6.0)), friction=float(rng.uniform(0.3, 0.6)),
          seed=seed_base + len(cases), profile=profile,
          noise_std=float(rng.uniform(0.05, 0.3))))
  return cases


def gen_specs(seed: int, n: int) -> list[str]:
  """``n`` generated-maze specs ``gen:<s>`` with distinct seeds drawn from ``seed``."""
  return instances_lib.generated(seed, n)


# ----------------------------------------------------------------------------- classes

CLASSES = {
    "abort: bounce into a wall": "Error (|F| > 60 N) while Bouncing or within 1 s after a "
                                 "bounce, near the best progress: the (alpha, beta) fixed on "
                                 "entering Bouncing keeps pushing into a wall of the corner "
                                 "(Bouncing only ends when |F| < F_th_low, which never comes)",
    "abort: wall-following": "Error in Exploration with no bounce in the last 1 s, the peg "
                             "sliding (>= 5 mm in the last 1 s) near its best progress while "
                             "the force rises: the direction Alg. 1 locked at F_th_high keeps "
                             "pushing into a wall that turns towards it (the outer wall of an "
                             "arc)",
    "abort: head-on": "Error in Exploration with no bounce in the last 1 s and the peg not "
                      "sliding (< 5 mm in the last 1 s), near its best progress",
    "abort: after turning back": "Error more than 0.05 m (arc length) behind the best progress "
                                 "reached: a bounce or Alg. 1 sent the peg back along the maze "
                                 "and it aborted on an earlier wall (often the entry cap)",
    "timeout: shuttling": "no outcome; the progress along the maze reversed >= 2 times by more "
                          "than 0.05 m: the peg shuttles along the channel (Alg. 1 turns the "
                          "direction back on the recoil of a head-on contact, r_high - r_low "
                          "pointing backwards)",
    "timeout: stuck": "no outcome by the limit, the peg moved < 10 mm in the last 10 s",
    "timeout: backwards": "no outcome and the final position is > 0.05 m (arc length) behind "
                          "the best progress reached (one turn back)",
    "timeout: oscillation": "no outcome, >= 4 bounces in the last 20 s and no new progress "
                            "along the maze in them: shuttling between walls on the spot",
    "timeout: slow": "no outcome, still progressing when time ran out",
}


def turnarounds(prog: np.ndarray, hysteresis: float = 0.05) -> int:
  """Reversals of the progress series (m) by more than ``hysteresis`` (m)."""
  n, sign, ext = 0, 0, float(prog[0])
  for p in np.asarray(prog, float):
    if sign >= 0:
      if p > ext:
        ext = p
      elif ext - p > hysteresis:
        n, sign, ext = n + (sign != 0), -1, p
    if sign < 0:
      if p < ext:
        ext = p
      elif p - ext > hysteresis:
        n, sign, ext = n + 1, 1, p
  return n


def _segment_kinds(spec: str) -> list[str]:
  mz = catalog.generate(int(spec[4:])) if spec.startswith("gen:") else maze_lib.resolve(spec)
  return [s.kind for s in mz.segments]


def place(spec: str, xy) -> str:
  """Where along the maze a point is: the kind of the segment it is nearest to, with
  ``corner`` for anything within 35 mm (arc length) of an L corner."""
  geom = catalog.geometry(spec)
  kinds = _segment_kinds(spec)
  s = float(maze_lib.progress(geom, np.asarray(xy, float)))
  corner_s = []
  for k, seg in enumerate(kinds):
    if seg == "corner":
      pieces = np.nonzero(geom.piece_segment == k)[0]
      if pieces.size:
        corner_s.append(geom.centerline_s[pieces[0]])
      else:  # a corner has no length: its position is where the next segment starts
        nxt = np.nonzero(geom.piece_segment > k)[0]
        corner_s.append(geom.centerline_s[nxt[0]] if nxt.size else geom.length)
  if corner_s and min(abs(s - c) for c in corner_s) < 0.035:
    return "corner"
  piece = int(np.clip(np.searchsorted(geom.centerline_s, s, side="right") - 1, 0,
                      len(geom.piece_segment) - 1))
  return kinds[int(geom.piece_segment[piece])]


def classify(case: Case, res: dict, tr: dict) -> tuple[str, dict]:
  """Failure class of one failed case from its trace and metrics (see ``CLASSES``).

  Returns (class name, details: where it happened, force and progress features).
  """
  geom = catalog.geometry(case.maze)
  t, x, mode = tr["t"], tr["x"], tr["mode"]
  fn = np.linalg.norm(tr["f_est"], axis=-1)
  prog = maze_lib.progress(geom, x)
  every = float(t[1] - t[0]) if len(t) > 1 else 0.05
  w = lambda sec: max(int(round(sec / every)), 1)  # noqa: E731
  info = {"best_progress": float(prog.max()), "final_progress": float(prog[-1]),
          "length": geom.length, "n_bounces": int(res["n_bounces"])}
  info["turnarounds"] = turnarounds(prog)
  info["where"] = place(case.maze, x[int(np.argmax(prog))])
  behind = prog.max() - prog[-1] > 0.05
  if res["outcome"] == "error":
    err = np.nonzero(mode == ERROR)[0]
    k = int(err[0]) if err.size else len(mode) - 1
    info["abort_at"] = place(case.maze, x[k])
    before = mode[max(k - w(1.0), 0):k]
    moved = float(np.linalg.norm(x[k] - x[max(k - w(1.0), 0)]))
    info["moved_last_1s"] = moved
    info["f_rise_2s"] = float(fn[k] - fn[max(k - w(2.0), 0)])
    if behind:
      return "abort: after turning back", info
    if np.any(before == BOUNCE):
      return "abort: bounce into a wall", info
    if moved >= 0.005:
      return "abort: wall-following", info
    return "abort: head-on", info
  last10 = slice(max(len(t) - w(10.0), 0), None)
  path10 = float(np.sum(np.linalg.norm(np.diff(x[last10], axis=0), axis=-1)))
  span10 = float(np.max(np.linalg.norm(x[last10] - x[-1], axis=-1)))
  info["path_last_10s"], info["span_last_10s"] = path10, span10
  k20 = max(len(t) - w(20.0), 0)
  entries = np.sum((mode[k20 + 1:] == BOUNCE) & (mode[k20:-1] != BOUNCE))
  info["bounces_last_20s"] = int(entries)
  gained = float(prog[k20:].max() - prog[:k20 + 1].max()) if k20 > 0 else float(prog.max())
  info["progress_gained_last_20s"] = gained
  if info["turnarounds"] >= 2:
    return "timeout: shuttling", info
  if span10 < 0.010:
    return "timeout: stuck", info
  entry_side = float((x[-1] - geom.entry) @ geom.entry_dir) < -0.01
  if behind or entry_side:
    return "timeout: backwards", info
  if entries >= 4 and gained < 0.02:
    return "timeout: oscillation", info
  return "timeout: slow", info


def plan_census(per_shipped: int, n_gen: int, seed: int) -> list[Case]:
  """The census's cases: each shipped maze ``per_shipped`` times and ``n_gen`` generated
  mazes, x the three profiles, drawn from ``default_rng(seed)``."""
  rng = np.random.default_rng(seed)
  mazes = [m for m in SHIPPED for _ in range(per_shipped)] + gen_specs(seed, n_gen)
  return sample_cases(rng, mazes, seed_base=seed * 1_000_000)


def planned_row(case: Case) -> dict:
  """The fields of a census row known before running it."""
  return {"case": dataclasses.asdict(case), "family": family(case.maze),
          "length": catalog.geometry(case.maze).length, "limit": case.limit()}


def brief(r: dict) -> dict:
  keys = ("outcome", "ct", "duration", "ed", "f_avg", "f_avg_true", "f_peak", "dx_max",
          "n_bounces", "t_bounce", "progress", "length", "limit")
  return {k: (None if isinstance(r[k], float) and math.isnan(r[k]) else r[k]) for k in keys}


def census_tables(rows: list[dict]) -> str:
  """Markdown: outcomes per family x profile, then failure classes per family and place."""
  lines = ["| family | profile | n | success | abort | timeout |", "|---|---|---|---|---|---|"]
  fams = sorted({r["family"] for r in rows}, key=lambda f: (f.startswith("gen"), f))
  for fam in fams:
    for prof in PROFILES:
      sel = [r for r in rows if r["family"] == fam and r["case"]["profile"] == prof]
      if sel:
        n = len(sel)
        cnt = {o: sum(r["outcome"] == o for r in sel) for o in metrics_lib.OUTCOMES}
        lines.append(f"| {fam} | {prof} | {n} | {cnt['success']} | {cnt['error']} | "
                     f"{cnt['timeout']} |")
  fails = [r for r in rows if r["outcome"] != "success"]
  lines += ["", "| class | count | " + " | ".join(fams) + " | where (segment kind) |",
            "|---|---|" + "---|" * len(fams) + "---|"]
  for cls in CLASSES:
    sel = [r for r in fails if r["class"] == cls]
    if not sel:
      continue
    per = " | ".join(str(sum(r["family"] == f for r in sel)) for f in fams)
    where: dict[str, int] = {}
    for r in sel:
      where[r["info"]["where"]] = where.get(r["info"]["where"], 0) + 1
    lines.append(f"| {cls} | {len(sel)} | {per} | "
                 + ", ".join(f"{k} {v}" for k, v in sorted(where.items())) + " |")
  return "\n".join(lines)


def rate(k: int, n: int) -> str:
  lo, hi = stats.wilson(k, n)
  return f"{k}/{n} = {100 * k / max(n, 1):.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def mean(vals) -> str:
  vals = np.array([v for v in vals if v is not None], float)
  return f"{vals.mean():.2f}" if vals.size else "-"


def pairs(rows: list[dict]) -> tuple[dict[tuple, dict[int, dict]], set[str]]:
  """A compare run's rows by instance (maze, start, friction, seed, profile, noise): {variant:
  row}; and the mazes left out because their start already counts as past the exit."""
  pair: dict[tuple, dict[int, dict]] = {}
  left_out = set()
  for r in rows:
    c = r["case"]
    if degenerate(Case(**c)):
      left_out.add(c["maze"])
      continue
    key = (c["maze"], c["lateral"], c["heading"], c["friction"], c["seed"], c["profile"],
           c["noise_std"])
    pair.setdefault(key, {})[c["variant"]] = r
  return pair, left_out


def compare_tables(rows: list[dict]) -> str:
  """Markdown: per family x profile x variant outcomes (Wilson 95 %), CT/ED/F_avg on the
  instances both variants complete, then failure classes per variant."""
  pair, left_out = pairs(rows)
  fams = sorted({r["family"] for r in rows}, key=lambda f: (f.startswith("gen"), f))
  lines = ["| family | profile | variant | success (95 % CI) | abort | timeout | "
           "both ok | CT (s) | ED (m) | F_avg (N) | F_avg true (N) |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
  groups = [(f, p) for f in fams for p in PROFILES] + [("gen (all)", "self-tuning")]
  for fam, prof in groups:
    sel = [v for k, v in pair.items() if k[5] == prof and len(v) == 2 and (
        v[0]["family"] == fam or (fam == "gen (all)" and v[0]["family"].startswith("gen")))]
    if not sel:
      continue
    both = [v for v in sel if v[0]["outcome"] == "success" and v[1]["outcome"] == "success"]
    for var, name in ((0, "paper"), (1, "robust")):
      rs = [v[var] for v in sel]
      n = len(rs)
      cnt = {o: sum(r["outcome"] == o for r in rs) for o in metrics_lib.OUTCOMES}
      lines.append(
          f"| {fam} | {prof} | {name} | {rate(cnt['success'], n)} | {cnt['error']} | "
          f"{cnt['timeout']} | {len(both)} | {mean(v[var]['ct'] for v in both)} | "
          f"{mean(v[var]['ed'] for v in both)} | {mean(v[var]['f_avg'] for v in both)} | "
          f"{mean(v[var]['f_avg_true'] for v in both)} |")
  if left_out:
    lines += ["", f"Left out (start already past the exit, see ``degenerate``): "
              f"{', '.join(sorted(left_out))}."]
  lines += ["", "| group (both variants succeed) | n | F_avg paper (N) | F_avg robust (N) | "
            "ratio of means | median per-instance ratio | robust F_avg <= 1.1 x paper |",
            "|---|---|---|---|---|---|---|"]
  for fam, prof in groups:
    both = [v for k, v in pair.items() if k[5] == prof and len(v) == 2
            and v[0]["outcome"] == "success" and v[1]["outcome"] == "success" and (
                v[0]["family"] == fam or (fam == "gen (all)" and v[0]["family"].startswith("gen")))]
    if both:
      a = np.array([v[0]["f_avg"] for v in both])
      b = np.array([v[1]["f_avg"] for v in both])
      lines.append(f"| {fam} {prof} | {len(both)} | {a.mean():.2f} | {b.mean():.2f} | "
                   f"{b.mean() / a.mean():.2f} | {np.median(b / a):.2f} | "
                   f"{int(np.sum(b <= 1.1 * a))}/{len(both)} |")
  lines += ["", "| failure class | paper | robust |", "|---|---|---|"]
  for cls in CLASSES:
    a = sum(r.get("class") == cls and r["case"]["variant"] == 0 for r in rows)
    b = sum(r.get("class") == cls and r["case"]["variant"] == 1 for r in rows)
    if a or b:
      lines.append(f"| {cls} | {a} | {b} |")
  # What the robust variant does on the instances the paper fails, per paper class.
  lines += ["", "| paper's failure class | n | robust success | robust abort | robust timeout |",
            "|---|---|---|---|---|"]
  for cls in CLASSES:
    sel = [v for v in pair.values() if len(v) == 2 and v[0].get("class") == cls]
    if sel:
      cnt = {o: sum(v[1]["outcome"] == o for v in sel) for o in metrics_lib.OUTCOMES}
      lines.append(f"| {cls} | {len(sel)} | {cnt['success']} | {cnt['error']} | "
                   f"{cnt['timeout']} |")
  return "\n".join(lines)
