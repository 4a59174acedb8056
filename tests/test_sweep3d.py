"""Sweeps of 3-D mazes (issue 29; docs/MAZES_3D.md): ``x_final`` has a z there, so a 3-D
sweep's results.csv has an ``x_final_z`` column (``results.columns(3)``) and its resume check
reads that header; a planar sweep's header is as it always was (the regression oracles:
tests/test_regression.py compares it with the recorded one).

The fast tests check the header and the resume check against the metrics a 3-D rollout
returns (``metrics.summarize`` of a 3-D accumulator, the cells ``sweep`` writes); the slow
one runs a tiny 3-D sweep (one compile, about 80 s on the 2-core CPU) and resumes it.
"""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import user_input
from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import configs
from mjx_explorer.study import sweep
from mjx_explorer.world import maze as maze_lib

SHAFT = maze_lib.MAZE_DIR / "3d" / "shaft.toml"


def _metrics(dim: int) -> dict:
  """One lane of the metrics a rollout of planner size ``dim`` returns."""
  met = metrics_lib.summarize(metrics_lib.init(jnp.array([0.1, 0.2, 0.3]), dim), np.int32(0),
                              0.001)
  return {k: np.asarray(v)[None] for k, v in met.items()}


@pytest.mark.parametrize("dim", [2, 3])
def test_the_header_fits_the_rows_of_its_planner_size(dim):
  """The metric cells of a rollout of size ``dim`` fill ``metric_columns(dim)`` exactly."""
  cells = results_lib.metric_cells(_metrics(dim), 0)
  cols = results_lib.metric_columns(dim)
  assert len(cells) == len(cols)
  xs = [c for c in cols if c.startswith("x_final_")]
  assert xs == ["x_final_x", "x_final_y", "x_final_z"][:dim]
  got = dict(zip(cols, cells))
  assert [float(got[c]) for c in xs] == pytest.approx([0.1, 0.2, 0.3][:dim])


def test_the_planar_header_is_unchanged():
  """``columns()`` is the planar header; the 3-D one adds x_final_z after x_final_y only."""
  two, three = results_lib.columns(), results_lib.columns(3)
  assert two == results_lib.columns(2) and "x_final_z" not in two
  j = three.index("x_final_z")
  assert three[:j] + three[j + 1:] == two and three[j - 1] == "x_final_y"


def _csv(path: Path, dim: int) -> None:
  path.write_text(results_lib.csv_line(results_lib.columns(dim)))


def test_resume_reads_the_header_of_its_planner_size(tmp_path):
  """A 3-D header is read at dim 3 (and by a reader that does not know the maze) and
  refused at dim 2, in one line; the planar one the other way round."""
  p3, p2 = tmp_path / "r3.csv", tmp_path / "r2.csv"
  _csv(p3, 3)
  _csv(p2, 2)
  assert results_lib.read_results(p3, dim=3)[0].header == results_lib.columns(3)
  assert results_lib.read_results(p3, dim=None)[0].header == results_lib.columns(3)
  assert results_lib.read_results(p2, dim=None)[0].header == results_lib.columns(2)
  with pytest.raises(user_input.UserError, match="header: columns differ"):
    results_lib.read_results(p3)
  with pytest.raises(user_input.UserError, match="header: columns differ"):
    results_lib.read_results(p2, dim=3)


CONFIG = f"""\
name = "t3"
seed = 1
instances = 4
chunk = 2
robot = "peg"
duration = 1.0
out = "{{out}}"

[params]
profile = "self-tuning"

[world]
mazes = ["{SHAFT}"]
lateral = [-0.004, 0.004]
heading = [-3.0, 3.0]
"""


def test_planner_dim_of_a_sweep(tmp_path):
  """3 for a sweep of 3-D mazes, 2 for a planar one (no compile)."""
  path = tmp_path / "s.toml"
  path.write_text(CONFIG.format(out=tmp_path / "out"))
  config = configs.load_sweep(path)
  planned = sweep.plan(config)
  assert sweep.planner_dim(planned, sweep.scene_config(config, planned)) == 3
  path.write_text(CONFIG.format(out=tmp_path / "out").replace(str(SHAFT), "l_corner"))
  config = configs.load_sweep(path)
  planned = sweep.plan(config)
  assert sweep.planner_dim(planned, sweep.scene_config(config, planned)) == 2


@pytest.mark.slow
def test_a_tiny_3d_sweep_writes_x_final_z_and_resumes(tmp_path):
  """Four 1 s instances of the shaft in two chunks: the first chunk, then a resume that runs
  the second only; the rows have x_final_z, the 3-D position (the peg starts at the
  entry's height, 0.12 m). Its parts are covered fast by the tests above."""
  path = tmp_path / "s.toml"
  path.write_text(CONFIG.format(out=tmp_path / "out"))
  config = configs.load_sweep(path)
  first = sweep.run(config, tmp_path / "out", max_chunks=1)
  assert first.ran_chunks == (0,) and not first.complete
  second = sweep.run(config, tmp_path / "out")
  assert second.ran_chunks == (1,) and second.skipped_chunks == (0,) and second.complete
  lines = (tmp_path / "out" / "results.csv").read_text().splitlines()
  assert lines[0].split(",") == list(results_lib.columns(3))
  rows = results_lib.read_results(tmp_path / "out" / "results.csv", config, 3)[0].rows()
  assert [int(r["index"]) for r in rows] == [0, 1, 2, 3]
  assert all(abs(float(r["x_final_z"]) - 0.12) < 0.02 for r in rows)
