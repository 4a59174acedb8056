"""``mjx-explorer tune`` on 3-D mazes (issue 29; docs/MAZES_3D.md): the gradient-free
estimators (``zeroth``, ``es``: the exact planner on 3-vectors) accept a 3-D maze; the pathwise
gradient (``grad``, ``blend``: the relaxed planner and soft metrics of
``loop/differentiable.py``, planar) is refused in one line naming the file and the field.

The fast tests build the tuner (mazes, scene and worlds; no compile); the slow one runs one
zeroth-order iteration end to end (one compile of the exact program, about 2 min on the
2-core CPU): its parts are the fast tests here and tests/test_rollout3d.py's closed loop.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mjx_explorer import cli
from mjx_explorer.study import tune
from mjx_explorer.world import maze as maze_lib

D3 = maze_lib.MAZE_DIR / "3d"

CONFIG = """\
name = "tune3d"
robot = "peg"
duration = {duration}
seed = 0
estimator = "{estimator}"
iterations = 1
out = "{out}"

[params]
profile = "self-tuning"

[tune]
f_low = [2.0, 8.0]

[es]
population = 1

[zeroth]
pairs = 1

[train]
mazes = ["{train}"]

[heldout]
mazes = ["{held}"]
"""


def _config(tmp_path: Path, estimator: str, train: str = str(D3 / "shaft.toml"),
            held: str = str(D3 / "ramp.toml"), duration: float = 2.0) -> Path:
  path = tmp_path / f"{estimator}.toml"
  path.write_text(CONFIG.format(estimator=estimator, out=tmp_path / "out", train=train,
                                held=held, duration=duration))
  return path


@pytest.mark.parametrize("estimator", ["zeroth", "es"])
def test_gradient_free_estimators_accept_a_3d_maze(tmp_path, estimator):
  """The tuner of a 3-D maze: the planner's vector size 3, box slots for every slab, and
  worlds whose exit is a 3-vector (the 3-D exit test of ``metrics.past_exit``)."""
  config = tune.load_config(_config(tmp_path, estimator))
  tuner = tune.Tuner(config)
  shaft = maze_lib.build(maze_lib.load(D3 / "shaft.toml"))
  assert tuner.dim == 3 and tuner.scene.wall_geom == "box"
  assert tuner.scene.n_walls >= len(shaft.slabs)
  assert np.shape(tuner.train.worlds.exit) == (1, 3)
  assert tuner.train.lengths[0] == pytest.approx(shaft.length)


def test_a_planar_tuner_keeps_its_scene(tmp_path):
  """A planar tuning run is as before: vector size 2, capsule walls."""
  config = tune.load_config(_config(tmp_path, "grad", train="l_corner", held="maze1"))
  tuner = tune.Tuner(config)
  assert tuner.dim == 2 and tuner.scene.wall_geom == "capsule"


@pytest.mark.parametrize("estimator", ["grad", "blend"])
def test_the_pathwise_gradient_is_refused_on_a_3d_maze(tmp_path, capsys, estimator):
  """One line naming the config file and its ``estimator`` field, exit 2, nothing written."""
  path = _config(tmp_path, estimator)
  assert cli.main(["tune", str(path), "--quiet"]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1
  assert err[0].startswith(f"mjx-explorer: error: {path}: estimator: '{estimator}' (the pathwise gradient) is planar")
  assert "zeroth" in err[0] and not (tmp_path / "out").exists()


def test_planar_and_3d_mazes_in_one_run_are_refused(tmp_path, capsys):
  path = _config(tmp_path, "zeroth", held="maze1")
  assert cli.main(["tune", str(path), "--quiet"]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and err[0].startswith(f"mjx-explorer: error: {path}: heldout.mazes: maze1 is planar")


@pytest.mark.slow
def test_one_zeroth_order_iteration_on_a_3d_maze(tmp_path):
  """One iteration of randomised smoothing on the shaft (1 pair, 2 s episodes), evaluated on
  the ramp: the history has a finite objective and gradient, the report is written."""
  path = _config(tmp_path, "zeroth")
  assert cli.main(["tune", str(path), "--quiet"]) == 0
  hist = (tmp_path / "out" / "history.csv").read_text().splitlines()
  assert len(hist) == 2
  row = dict(zip(hist[0].split(","), hist[1].split(",")))
  assert np.isfinite(float(row["objective"])) and np.isfinite(float(row["grad_f_low"]))
  tuned = json.loads((tmp_path / "out" / "tuned.json").read_text())
  assert "f_low" in json.dumps(tuned)
