"""The 3-D mazes' results tables (issue 29; docs/MAZES_3D.md), rendered by ``study.doc_tables``
from committed raw outputs: ``mjx-explorer run``'s ``metrics.json`` (kind ``mazes3d-runs``)
and ``mjx-explorer sweep``'s results.csv.gz (kinds ``mazes3d-sweep``, ``mazes3d-aborts``)."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

from mjx_explorer.study import table_inputs


def _num(v, fmt: str) -> str:
  return "-" if v is None else format(v, fmt)


def runs_table(root: Path, meta: Mapping) -> str:
  """Per run and profile: the maze, the robot, the payload error (kg, the gravity-compensation
  error that loads F_z), the starts, the outcome (the ``run`` summary's successes with their
  Wilson 95 % interval and aborts; one start: its outcome) and the means of CT (successes),
  ED, F_avg and dx_max."""
  lines = ["| maze | robot | payload error (kg) | profile | starts | outcome | CT (s) | ED (m) | "
           "F_avg (N) | dx_max (m) |", "|---|---|---:|---|---:|---|---:|---:|---:|---:|"]
  for path in table_inputs.paths(root, meta):
    data = table_inputs.read_json(path)
    maze = Path(data["maze"]).stem
    for profile, entry in data["profiles"].items():
      s = entry.get("summary") or entry["instances"][0]
      dm = entry["params"].get("payload_error") or 0.0
      lines.append(f"| {maze} | {data['robot']} | {dm:g} | {profile} | "
                   f"{len(entry['instances'])} | {s['outcome']} | {_num(s['ct'], '.1f')} | "
                   f"{_num(s['ed'], '.3f')} | {_num(s['f_avg'], '.1f')} | "
                   f"{_num(s['dx_max'], '.3f')} |")
  return "\n".join(lines)


# ------------------------------------------------------------------------ the sweeps' table

SWEEP_COLUMNS = ("ct", "ed", "f_avg", "dx_max")


def _t95(vals) -> tuple[float, float]:
  """Mean and the half-width of its 95 % Student-t interval (nan below two values)."""
  import math  # noqa: PLC0415
  from scipy import stats as sstats  # noqa: PLC0415
  v = [x for x in vals if math.isfinite(x)]
  if not v:
    return math.nan, math.nan
  m = sum(v) / len(v)
  if len(v) < 2:
    return m, math.nan
  sd = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))
  return m, float(sstats.t.ppf(0.975, len(v) - 1)) * sd / math.sqrt(len(v))


def _pm(mean_half: tuple[float, float], fmt: str) -> str:
  m, h = mean_half
  if m != m:  # nan
    return "-"
  return format(m, fmt) + ("" if h != h else f" ± {format(h, fmt)}")


def sweep_rows(root: Path, meta: Mapping) -> list[tuple[str, dict]]:
  """(robot, row) of every row of the sweeps' results.csv(.gz) (``meta["data"]``:
  ``robot=path, ...``)."""
  return [(robot, r) for robot, p in table_inputs.labelled(root, meta)
          for r in table_inputs.read_csv(p)]


def sweep_table(root: Path, meta: Mapping) -> str:
  """Per maze, robot and profile of the 3-D sweeps (``mjx-explorer sweep``, rows with
  ``x_final_z``): the starts, successes with their Wilson 95 % interval, aborts at f_abort
  and timeouts, and the means with their 95 % Student-t half-width of CT (over the
  successes), ED, F_avg (the estimate the planner saw) and dx_max (over every start)."""
  rows = sweep_rows(root, meta)
  head = ("maze", "robot", "profile", "starts", "success [95 % CI]", "abort (60 N)", "timeout",
          "CT (s), successes", "ED (m)", "F_avg (N)", "dx_max (m)")
  out = ["| " + " | ".join(head) + " |", "|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|"]
  mazes = list(dict.fromkeys(Path(r["maze"]).stem for _, r in rows))
  robots = list(dict.fromkeys(robot for robot, _ in rows))
  for robot in robots:
    for maze in mazes:
      for prof in table_inputs.PROFILE_ORDER:
        sel = [r for rb, r in rows if rb == robot and Path(r["maze"]).stem == maze
               and table_inputs.PROFILE_GAINS.get((table_inputs.num(r["k_max"]),
                                                  table_inputs.num(r["k_min"]))) == prof]
        if not sel:
          continue
        ok = [r for r in sel if r["outcome"] == "success"]
        num = lambda rs, c: [table_inputs.num(r[c]) for r in rs]
        cells = [maze, robot, prof, str(len(sel)), table_inputs.rate(len(ok), len(sel)),
                 str(sum(r["outcome"] == "error" for r in sel)),
                 str(sum(r["outcome"] == "timeout" for r in sel)),
                 _pm(_t95(num(ok, "ct")), ".1f"), _pm(_t95(num(sel, "ed")), ".3f"),
                 _pm(_t95(num(sel, "f_avg")), ".1f"), _pm(_t95(num(sel, "dx_max")), ".3f")]
        out.append("| " + " | ".join(cells) + " |")
  return "\n".join(out)


# ---------------------------------------------------------------- where the aborts happen


def abort_place(maze, geom, xyz) -> dict:
  """Where a point (3,) (a run's ``x_final`` at its abort) lies in a 3-D maze: the nearest
  centre-line piece, its segment and kind, the path length there ``s`` (m), the distance
  along the piece from its nearest joint (m: on a helix, from the nearest chord joint, where
  two flat chord slabs meet), the offset across the channel towards the inner wall of a turn
  (m; for a level line or a shaft, towards the left wall) and the height above the centre
  line (m)."""
  import numpy as np  # noqa: PLC0415
  p = np.asarray(xyz, float)
  a, ab = geom.centerline[:-1], np.diff(geom.centerline, axis=0)
  u = np.clip(np.sum((p - a) * ab, -1) / np.sum(ab * ab, -1), 0.0, 1.0)
  k = int(np.argmin(np.linalg.norm(p - a - u[:, None] * ab, axis=-1)))
  seg = int(geom.piece_segment[k])
  length = float(np.linalg.norm(ab[k]))
  d = ab[k] / length
  plan = np.array([d[0], d[1], 0.0])
  if np.linalg.norm(plan) < 1e-9:  # a shaft: left of the entry heading
    plan = np.array([geom.heading[0], geom.heading[1], 0.0])
  plan /= np.linalg.norm(plan)
  n = np.array([-plan[1], plan[0], 0.0])
  rel = p - (a[k] + u[k] * ab[k])
  sg = maze.segments[seg]
  kind = "helix" if sg.kind == "arc" and sg.rise else ("ramp" if sg.kind == "line" and sg.rise
                                                        else sg.kind)
  inner = -1.0 if sg.kind == "arc" and sg.turn < 0 else 1.0  # a right turn's inner wall: right
  return {"piece": k, "segment": seg, "kind": kind,
          "s": float(geom.centerline_s[k] + u[k] * length),
          "from_joint": float(min(u[k], 1.0 - u[k]) * length),
          "inner": float(inner * rel @ n), "up": float(rel @ np.cross(d, n))}


NEAR_JOINT = 0.003
"""m: an abort this close to a chord joint (along the piece) counts as at the joint."""


def aborts_table(root: Path, meta: Mapping) -> str:
  """Where the aborts of the 3-D sweeps happen (``abort_place`` of each aborted run's
  ``x_final``, the position at the abort): per maze, robot and profile with aborts, the
  pieces they happen on, the path length s there (median and range), how many lie within
  ``NEAR_JOINT`` of a joint of the centre line's pieces (a helix's chord joints; the share
  a uniform spread along the pieces would give, in brackets), the medians of the offset
  towards the turn's inner wall and of the height above the centre line (in a shaft: the
  offset against the heading), and the median bounces before the abort. The peg touches a
  side wall at an offset of w/2 - r (7.5 mm in the shipped 45 mm channels), the floor or the
  ceiling at (H - peg length)/2 (7.5 mm at 70 mm)."""
  import numpy as np  # noqa: PLC0415
  from mjx_explorer.world import maze as maze_lib  # noqa: PLC0415
  rows = sweep_rows(root, meta)
  head = ("maze", "robot", "profile", "aborts", "on", "s (m): median [range]",
          f"within {1000 * NEAR_JOINT:g} mm of a joint [uniform]", "towards inner wall (mm)",
          "above axis (mm)", "bounces")
  out = ["| " + " | ".join(head) + " |", "|---|---|---|---:|---|---|---|---:|---:|---:|"]
  built: dict[str, tuple] = {}
  for robot in dict.fromkeys(rb for rb, _ in rows):
    for spec in dict.fromkeys(r["maze"] for _, r in rows):
      if spec not in built:
        mz = maze_lib.load(root / spec)
        built[spec] = (mz, maze_lib.build(mz))
      mz, geom = built[spec]
      for prof in table_inputs.PROFILE_ORDER:
        sel = [r for rb, r in rows if rb == robot and r["maze"] == spec
               and r["outcome"] == "error"
               and table_inputs.PROFILE_GAINS.get((table_inputs.num(r["k_max"]),
                                                  table_inputs.num(r["k_min"]))) == prof]
        if not sel:
          continue
        places = [abort_place(mz, geom, [float(r[f"x_final_{c}"]) for c in "xyz"])
                  for r in sel]
        on = dict.fromkeys(p["kind"] for p in places)
        s = np.array([p["s"] for p in places])
        near = sum(p["from_joint"] <= NEAR_JOINT for p in places)
        pieces = np.diff(geom.centerline_s)[sorted({p["piece"] for p in places})]
        uniform = float(np.mean(np.minimum(1.0, 2 * NEAR_JOINT / pieces)))
        cells = [Path(spec).stem, robot, prof, str(len(sel)),
                 ", ".join(f"{k} {sum(p['kind'] == k for p in places)}" for k in on),
                 f"{np.median(s):.3f} [{s.min():.3f}, {s.max():.3f}]",
                 f"{near}/{len(sel)} [{100 * uniform:.0f} %]",
                 f"{1000 * np.median([p['inner'] for p in places]):.1f}",
                 f"{1000 * np.median([p['up'] for p in places]):.1f}",
                 f"{np.median([table_inputs.num(r['n_bounces']) for r in sel]):g}"]
        out.append("| " + " | ".join(cells) + " |")
  return "\n".join(out)
