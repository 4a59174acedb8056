"""Plots: every figure renders to a non-empty PNG; the heat map shows the success rates."""


import numpy as np
import pytest

pytest.importorskip("matplotlib")

from mjx_explorer.loop import rollout  # noqa: E402
from mjx_explorer.viz import paper as paper_plots  # noqa: E402
from mjx_explorer.world import maze as maze_lib  # noqa: E402

# One xdist worker runs this module: its module-scoped fixture is built once (README).
pytestmark = pytest.mark.xdist_group(__name__)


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


def test_trajectory_and_time_figures_render(tmp_path):
  trace = synthetic_trace()
  geometry = maze_lib.build(maze_lib.resolve("l_corner"))
  fig = paper_plots.trajectory_figure(geometry, trace, ["a", "b"], [(1000.0, 300.0)] * 2)
  paper_plots.save(fig, tmp_path / "traj.png")
  assert_png(tmp_path / "traj.png")
  # After the outcome the path is grey: the live, mode-coloured part stops at `end`.
  t = np.asarray(trace.t)[:, 0]
  end = float(t[len(t) // 2])
  fig = paper_plots.trajectory_figure(geometry, trace, ["a", "b"], [(1000.0, 300.0)] * 2,
                                      ends=[end, t[-1]])
  lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
  explore = lines["Exploration"].get_xydata()
  assert np.isnan(explore[len(t) // 2 + 1:]).all() and not np.isnan(explore[:len(t) // 2]).all()
  after = lines["after the outcome"].get_xydata()
  assert np.isfinite(after[len(t) // 2 + 1:]).all()
  assert "after the outcome" not in {ln.get_label() for ln in fig.axes[1].get_lines()}
  paper_plots.save(fig, tmp_path / "traj_end.png")
  fig = paper_plots.time_figure(trace, ["self-tuning", "high"], [(1000.0, 300.0), (1000.0, 1000.0)])
  assert len(fig.axes) == 6
  paper_plots.save(fig, tmp_path / "sub" / "time.png")
  assert_png(tmp_path / "sub" / "time.png")


def test_stiffness_along_path_and_force():
  trace = synthetic_trace()
  n = len(trace.t)
  k_path = paper_plots.stiffness_along(trace, 0, 1000.0, 300.0, "path")
  # Moving along u1 (both halves): the stiffness along the path is k_max.
  np.testing.assert_allclose(k_path[5:n // 2 - 5], 1000.0, rtol=1e-6)
  np.testing.assert_allclose(k_path[n // 2 + 5:-5], 1000.0, rtol=1e-6)
  k_force = paper_plots.stiffness_along(trace, 0, 1000.0, 300.0, "force")
  assert np.all(np.isnan(k_force[:n // 2 - 20]))            # no contact: undefined
  np.testing.assert_allclose(k_force[n // 2 - 20:n // 2], 1000.0)  # wall ahead, along u1
  np.testing.assert_allclose(k_force[n // 2 + 1:], 300.0)    # force across u1: k_min
  const = paper_plots.stiffness_along(trace, 0, 500.0, 500.0, "force")
  np.testing.assert_allclose(const[n // 2:], 500.0)


@pytest.fixture(scope="module")
def recording():
  from mjx_explorer import params
  from mjx_explorer.study import instances as instances_lib
  from mjx_explorer.viz import render
  inst = instances_lib.Instance("l_corner", lateral=0.002, seed=3)
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for([inst], robot="peg"), duration=0.6)
  return render.record(cfg, inst, params.make("self-tuning"), every=100, segment=0.3), cfg, inst


def test_render_record_replays_the_runner(recording):
  """The recording's rows are the runner's trace at the same steps; qpos is the peg's pose."""
  from mjx_explorer import params
  from mjx_explorer.study import instances as instances_lib
  from mjx_explorer.loop import runner as runner_lib
  rec, cfg, inst = recording
  assert len(rec) == 6 and rec.qpos.shape == (6, 3)
  traced = rollout.RolloutConfig(scene=cfg.scene, duration=cfg.duration, trace_every=100)
  _, trace = runner_lib.Runner(traced, segment=0.3).run(
      instances_lib.worlds(cfg.scene, [inst]), params.make("self-tuning"),
      instances_lib.keys([inst]))
  n = len(rec)  # the runner runs whole segments of 500 steps: compare the first rows
  np.testing.assert_allclose(rec.trace.t, trace.t[:n], atol=1e-9)
  np.testing.assert_allclose(rec.trace.x, trace.x[:n], atol=1e-5)
  np.testing.assert_allclose(rec.trace.x_des, trace.x_des[:n], atol=1e-5)
  # The floating peg's qpos is its tcp one step later: within a step's travel of x.
  np.testing.assert_allclose(rec.qpos[:, :2], rec.trace.x[:, 0, :2], atol=1e-3)
  assert np.all(rec.trace.x[1:, 0, 0] > rec.trace.x[:-1, 0, 0])  # moving along +x


def test_render_frames_or_skip(recording, tmp_path):
  from mjx_explorer.viz import render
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
