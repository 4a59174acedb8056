"""The wall window as a sweep option: ``window`` / ``window_every`` reach the scene, change the
model (K wall slots instead of one per wall), keep the hash of full-scene sweeps, and give a
``window_overflow`` column. (That a windowed rollout gives the full scene's outcomes is
tests/test_window.py.)"""

import pytest

from mjx_explorer import user_input
from mjx_explorer.study import configs, results, sweep
from mjx_explorer.world import scene

BASE = {"name": "w", "instances": 4, "robot": "peg", "duration": 2.0,
        "world": {"mazes": ["maze1", "maze2"]}}


def _planned_scene(data):
  cfg = configs.parse_sweep(data, "w.toml")
  planned = sweep.plan(cfg)
  return cfg, sweep.scene_config(cfg, planned)


def test_window_reaches_the_scene_and_the_model():
  cfg0, full = _planned_scene(BASE)
  cfg8, win = _planned_scene({**BASE, "window": 8, "window_every": 10})
  assert (full.window, win.window, win.window_every) == (0, 8, 10)
  assert win.n_walls == full.n_walls  # the maze capacity stays; the model holds 8 slots
  n_wall_geoms = lambda c: len(scene.ids(c).wall_geoms)  # noqa: E731
  assert n_wall_geoms(full) == full.n_walls and n_wall_geoms(win) == 8
  assert cfg8.hash != cfg0.hash
  # A full-scene config hashes as before the option existed (old sweeps still resume).
  assert "window" not in cfg0.to_dict() and cfg8.to_dict()["window"] == 8
  assert configs.parse_sweep(cfg8.to_dict(), "manifest").window == 8


@pytest.mark.parametrize("bad,field", [({"window": -1}, "window"),
                                       ({"window_every": 0}, "window_every"),
                                       ({"window": "8"}, "window")])
def test_bad_window_values_are_one_line(bad, field):
  with pytest.raises(user_input.UserError, match=rf"^w\.toml: {field}: "):
    configs.parse_sweep({**BASE, **bad}, "w.toml")


def test_results_have_the_overflow_column_last():
  assert results.columns()[-1] == "window_overflow"


@pytest.mark.parametrize("flag", [["--window", "-1"], ["--window", "8", "--window-every", "0"]])
def test_bad_run_window_flags_are_one_line(flag, capsys, tmp_path):
  from mjx_explorer import cli
  rc = cli.main(["run", "--maze", "maze1", "--robot", "peg", "--out", str(tmp_path / "o"), *flag])
  err = capsys.readouterr().err.strip().splitlines()
  assert rc == 2 and len(err) == 1 and "window" in err[0]
  assert not (tmp_path / "o").exists()
