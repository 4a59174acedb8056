"""Plots: every figure renders to a non-empty PNG; the heat map shows the success rates."""

import csv

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from mjx_explorer import maze as maze_lib  # noqa: E402
from mjx_explorer import plotting  # noqa: E402
from mjx_explorer import rollout  # noqa: E402


def synthetic_trace(n=240, batch=2):
  """A time-major trace: along +x for half the time, then along +y, a bounce in between."""
  t = np.arange(1, n + 1) * 0.05
  half = n // 2
  path = np.zeros((n, 2))
  path[:half, 0] = 0.04 * t[:half]
  path[half:, 0] = path[half - 1, 0]
  path[half:, 1] = 0.04 * (t[half:] - t[half - 1])
  u1 = np.zeros((n, 3))
  u1[:half, 0] = 1.0
  u1[half:, 1] = 1.0
  f = np.zeros((n, 2))
  f[half - 20:half, 0] = -8.0       # a wall ahead
  f[half:, 0] = 3.0                 # pushed sideways while going along +y
  mode = np.zeros(n, np.int32)
  mode[half - 10:half] = 1
  x = np.concatenate([path, np.full((n, 1), 0.13)], axis=1)
  x_des = path + np.array([0.003, 0.001])
  tile = lambda a: np.repeat(a[:, None], batch, axis=1)
  return rollout.TraceRow(t=tile(t), x=tile(x), x_des=tile(x_des), f_est=tile(f),
                          f_true=tile(1.05 * f), mode=tile(mode), u1=tile(u1))


def assert_png(path):
  import matplotlib.image as mpimg
  assert path.is_file() and path.stat().st_size > 5000, path
  img = mpimg.imread(path)
  assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
  assert float(img[..., :3].std()) > 0.01  # not a blank canvas


def sweep_rows():
  """Results rows as read from results.csv (text cells): f_low x f_high, known outcomes."""
  rng = np.random.default_rng(3)
  rows = []
  for i in range(90):
    f_low = [4.0, 5.0, 6.0][i % 3]
    f_high = [7.0, 9.0][(i // 3) % 2]
    if f_low == 6.0 and f_high == 7.0:
      f_high = 9.0  # leaves the cell (6, 7) empty
    p = {4.0: 0.9, 5.0: 0.5, 6.0: 0.2}[f_low] * (1.0 if f_high == 7.0 else 0.6)
    outcome = "success" if rng.random() < p else ("error" if i % 2 else "timeout")
    rows.append({"index": str(i), "f_low": str(f_low), "f_high": str(f_high),
                 "k_max": str(600.0 + 6.0 * i), "maze": ["l_corner", "gen:12"][i % 2],
                 "outcome": outcome, "ct": str(20.0 + i % 7) if outcome == "success" else "nan",
                 "f_avg": str(2.0 + 0.1 * (i % 11))})
  return rows


def test_trajectory_and_time_figures_render(tmp_path):
  trace = synthetic_trace()
  geometry = maze_lib.build(maze_lib.resolve("l_corner"))
  fig = plotting.trajectory_figure(geometry, trace, ["a", "b"], [(1000.0, 300.0)] * 2)
  plotting.save(fig, tmp_path / "traj.png")
  assert_png(tmp_path / "traj.png")
  # After the outcome the path is grey: the live, mode-coloured part stops at `end`.
  t = np.asarray(trace.t)[:, 0]
  end = float(t[len(t) // 2])
  fig = plotting.trajectory_figure(geometry, trace, ["a", "b"], [(1000.0, 300.0)] * 2,
                                   ends=[end, t[-1]])
  lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
  explore = lines["Exploration"].get_xydata()
  assert np.isnan(explore[len(t) // 2 + 1:]).all() and not np.isnan(explore[:len(t) // 2]).all()
  after = lines["after the outcome"].get_xydata()
  assert np.isfinite(after[len(t) // 2 + 1:]).all()
  assert "after the outcome" not in {ln.get_label() for ln in fig.axes[1].get_lines()}
  plotting.save(fig, tmp_path / "traj_end.png")
  fig = plotting.time_figure(trace, ["self-tuning", "high"], [(1000.0, 300.0), (1000.0, 1000.0)])
  assert len(fig.axes) == 6
  plotting.save(fig, tmp_path / "sub" / "time.png")
  assert_png(tmp_path / "sub" / "time.png")


def test_stiffness_along_path_and_force():
  trace = synthetic_trace()
  n = len(trace.t)
  k_path = plotting.stiffness_along(trace, 0, 1000.0, 300.0, "path")
  # Moving along u1 (both halves): the stiffness along the path is k_max.
  np.testing.assert_allclose(k_path[5:n // 2 - 5], 1000.0, rtol=1e-6)
  np.testing.assert_allclose(k_path[n // 2 + 5:-5], 1000.0, rtol=1e-6)
  k_force = plotting.stiffness_along(trace, 0, 1000.0, 300.0, "force")
  assert np.all(np.isnan(k_force[:n // 2 - 20]))            # no contact: undefined
  np.testing.assert_allclose(k_force[n // 2 - 20:n // 2], 1000.0)  # wall ahead, along u1
  np.testing.assert_allclose(k_force[n // 2 + 1:], 300.0)    # force across u1: k_min
  const = plotting.stiffness_along(trace, 0, 500.0, 500.0, "force")
  np.testing.assert_allclose(const[n // 2:], 500.0)


def test_heatmap_cells_are_the_success_rates(tmp_path):
  rows = sweep_rows()
  grid = plotting.success_heatmap(rows, "f_low", "f_high")
  # Independent NumPy computation of the rates.
  f_low = np.array([float(r["f_low"]) for r in rows])
  f_high = np.array([float(r["f_high"]) for r in rows])
  ok = np.array([r["outcome"] == "success" for r in rows], float)
  xs, ys = np.unique(f_low), np.unique(f_high)
  want = np.full((len(ys), len(xs)), np.nan)
  counts = np.zeros((len(ys), len(xs)), int)
  for iy, y in enumerate(ys):
    for ix, x in enumerate(xs):
      sel = (f_low == x) & (f_high == y)
      counts[iy, ix] = sel.sum()
      if sel.any():
        want[iy, ix] = ok[sel].mean()
  assert grid.x_labels == ["4", "5", "6"] and grid.y_labels == ["7", "9"]
  np.testing.assert_array_equal(grid.n, counts)
  shown = grid.image.get_array()
  assert np.ma.is_masked(shown) and shown.mask[0, 2] and counts[0, 2] == 0
  np.testing.assert_allclose(np.ma.filled(shown, np.nan), want, equal_nan=True)
  # The cell labels carry the counts.
  texts = {t.get_text() for t in grid.figure.axes[0].texts}
  assert f"{int(ok[(f_low == 4) & (f_high == 7)].sum())}/{counts[0, 0]}" in " ".join(texts)
  plotting.save(grid.figure, tmp_path / "heat.png")
  assert_png(tmp_path / "heat.png")


def test_heatmap_bins_a_random_parameter_and_groups_text():
  rows = sweep_rows()
  grid = plotting.success_grid(rows, "k_max", "maze", bins=4)
  assert len(grid.x_labels) == 4 and grid.y_labels == ["l_corner", "gen:12"]
  assert grid.n.sum() == len(rows)
  k_max = np.array([float(r["k_max"]) for r in rows])
  edges = np.linspace(k_max.min(), k_max.max(), 5)
  first = (k_max < edges[1]) & np.array([r["maze"] == "l_corner" for r in rows])
  assert grid.n[0, 0] == first.sum()


def test_distributions_and_success_by_render(tmp_path):
  rows = sweep_rows()
  fig = plotting.distributions(rows, by="maze")
  ax_ct = fig.axes[0]
  n_ct = sum(r["outcome"] == "success" for r in rows)
  labels = [t.get_text() for t in ax_ct.get_legend().get_texts()]
  counts = [int(l.split("n=")[1].rstrip(")")) for l in labels]
  assert sum(counts) == n_ct  # CT counts the successes only
  plotting.save(fig, tmp_path / "dist.png")
  assert_png(tmp_path / "dist.png")
  fig = plotting.success_by(rows, "f_low")
  heights = [p.get_height() for p in fig.axes[0].patches]
  f_low = np.array([float(r["f_low"]) for r in rows])
  ok = np.array([r["outcome"] == "success" for r in rows])
  np.testing.assert_allclose(heights, [ok[f_low == v].mean() for v in (4.0, 5.0, 6.0)])
  plotting.save(fig, tmp_path / "by.png")
  assert_png(tmp_path / "by.png")


@pytest.mark.parametrize("columns", ["tune", "generic"])
def test_tuning_curve_from_history_csv(tmp_path, columns):
  path = tmp_path / "history.csv"
  objective = [30.0, 25.0, 22.5, 21.0, 20.6]
  with open(path, "w", newline="") as f:
    w = csv.writer(f)
    if columns == "tune":  # tune.py's history.csv
      w.writerow(["iteration", "estimator", "objective", "success", "instances", "nonfinite",
                  "grad_norm", "wall_s", "k_min", "f_high", "grad_k_min", "grad_f_high"])
      for i, j in enumerate(objective):
        w.writerow([i, "es", j, 0.5 + 0.1 * i, 16, 0, 1.0, 2.0, 300 - 20 * i, 7 + 0.1 * i,
                    0.1, -0.2])
    else:
      w.writerow(["iteration", "objective"])
      for i, j in enumerate(objective):
        w.writerow([i, j])
  fig = plotting.tuning_curve(path)
  line = fig.axes[0].get_lines()[0]
  np.testing.assert_allclose(line.get_ydata(), objective)
  if columns == "tune":
    assert len(fig.axes) == 3  # objective, parameters, success twin axis
    labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert any(l.startswith("k_min") for l in labels) and not any("grad" in l for l in labels)
  plotting.save(fig, tmp_path / "curve.png")
  assert_png(tmp_path / "curve.png")


def test_before_after_renders(tmp_path):
  fig = plotting.before_after({"initial": {"objective": 30.0, "success": 0.5, "f_avg": 4.0,
                                           "ct_success": 20.0},
                               "tuned": {"objective": 22.0, "success": 0.75, "f_avg": 3.0,
                                         "ct_success": 19.0}})
  assert [p.get_height() for p in fig.axes[0].patches] == [30.0, 22.0]
  plotting.save(fig, tmp_path / "ba.png")
  assert_png(tmp_path / "ba.png")


# ------------------------------------------------------------------------------ rendering


@pytest.fixture(scope="module")
def recording():
  from mjx_explorer import experiment, params, render
  inst = experiment.Instance("l_corner", lateral=0.002, seed=3)
  cfg = rollout.RolloutConfig(scene=experiment.scene_for([inst], robot="peg"), duration=0.6)
  return render.record(cfg, inst, params.make("self-tuning"), every=100, segment=0.3), cfg, inst


def test_render_record_replays_the_runner(recording):
  """The recording's rows are the runner's trace at the same steps; qpos is the peg's pose."""
  from mjx_explorer import experiment, params
  rec, cfg, inst = recording
  assert len(rec) == 6 and rec.qpos.shape == (6, 3)
  traced = rollout.RolloutConfig(scene=cfg.scene, duration=cfg.duration, trace_every=100)
  _, trace = experiment.Runner(traced, segment=0.3).run(
      experiment.worlds(cfg.scene, [inst]), params.make("self-tuning"), experiment.keys([inst]))
  n = len(rec)  # the runner runs whole segments of 500 steps: compare the first rows
  np.testing.assert_allclose(rec.trace.t, trace.t[:n], atol=1e-9)
  np.testing.assert_allclose(rec.trace.x, trace.x[:n], atol=1e-5)
  np.testing.assert_allclose(rec.trace.x_des, trace.x_des[:n], atol=1e-5)
  # The floating peg's qpos is its tcp one step later: within a step's travel of x.
  np.testing.assert_allclose(rec.qpos[:, :2], rec.trace.x[:, 0, :2], atol=1e-3)
  assert np.all(rec.trace.x[1:, 0, 0] > rec.trace.x[:-1, 0, 0])  # moving along +x


def test_render_frames_or_skip(recording, tmp_path):
  from mjx_explorer import render
  ok, why = render.available()
  if not ok:
    assert "MUJOCO_GL" in why  # one clear line saying what to set
    pytest.skip(why)
  rec = recording[0]
  frames = render.frames(rec, width=160, height=120, stride=2, label="test")
  assert len(frames) == 3 and frames[0].shape == (120, 160, 3) and frames[0].dtype == np.uint8
  assert frames[0].std() > 5 and not np.array_equal(frames[0], frames[-1])  # the peg moved
  plain = render.frames(rec, width=160, height=120, stride=6, ellipsoid=False, force=False)
  assert not np.array_equal(plain[0], frames[0])  # the ellipsoid is drawn
  path = render.write_video(frames, tmp_path / "v.gif", fps=5)
  assert path.stat().st_size > 1000


def test_levels_group_many_text_values():
  values = np.array(["a"] * 5 + ["b"] * 3 + [f"gen:{i}" for i in range(20)], object)
  labels, idx = plotting.levels(values, max_levels=4)
  assert labels == ["a", "b", "gen:0", "other"]
  assert np.bincount(idx).tolist() == [5, 3, 1, 19]
