"""mjx-explorer calibrate (issue 16): the objective on a hand-made case, the design, bad
configs refused before compute, a tiny calibration that writes its history and resumes."""

import math
from pathlib import Path

import numpy as np
import pytest

from mjx_explorer import cli
from mjx_explorer.study import calibrate as cal
from mjx_explorer.study import calibrate_run
from mjx_explorer.study import design
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import scenes

W = {"complete": 1.0, "ct": 0.25, "ed": 0.25, "f_avg": 0.25, "dx_max": 0.25}


def test_distance_of_a_hand_made_case():
  # high: all complete at the paper's numbers; low: 1 of 2, CT 10 % long, the rest exact;
  # self-tuning: none complete (CT, ED count 1 each), F_avg 22 N (paper 11: error 1), dx_max exact.
  high = {"p": 1.0, **cal.PAPER["high"]}
  low = {"p": 0.5, **cal.PAPER["low"], "ct": 39.6}
  st = {"p": 0.0, "ct": float("nan"), "ed": float("nan"), "f_avg": 22.0, "dx_max": 0.04}
  d = cal.distance({"high": high, "low": low, "self-tuning": st}, W)
  assert d["p_all"] == 0.0 and d["complete"] == 1.0
  assert math.isclose(d["ct"], (0.0 + 0.1 + 1.0) / 3)
  assert math.isclose(d["ed"], 1.0 / 3) and math.isclose(d["f_avg"], 1.0 / 3)
  assert d["dx_max"] == 0.0
  want = 1.0 + 0.25 * ((1.1 / 3) + (1 / 3) + (1 / 3) + 0.0)
  assert math.isclose(d["distance"], want)
  perfect = cal.distance({p: {"p": 1.0, **v} for p, v in cal.PAPER.items()}, W)
  assert perfect["distance"] == 0.0 and perfect["p_all"] == 1.0


def test_profile_stats_use_successes_and_fall_back_for_forces():
  ok = np.array([True, False, True])
  met = {"ct": np.array([30.0, np.nan, 34.0]), "ed": np.array([1.1, 0.5, 1.2]),
         "f_avg": np.array([10.0, 40.0, 20.0]), "dx_max": np.array([0.04, 0.2, 0.06])}
  s = cal.profile_stats(ok, met)
  assert s["p"] == pytest.approx(2 / 3) and s["ct"] == 32.0 and s["f_avg"] == 15.0
  none = cal.profile_stats(np.zeros(3, bool), met)
  assert math.isnan(none["ct"]) and math.isnan(none["ed"])
  assert none["f_avg"] == pytest.approx(70 / 3)  # all starts when none completes


@pytest.mark.parametrize("kind", ["lhs", "maximin"])
def test_every_latin_hypercube_has_one_point_per_stratum(kind):
  pts = design.points(kind, np.random.default_rng(3), 11, 4)
  assert pts.shape == (11, 4) and ((0 <= pts) & (pts < 1)).all()
  for j in range(4):
    assert sorted(np.floor(pts[:, j] * 11).astype(int)) == list(range(11))


def test_sobol_design_and_the_former_design_reproduces():
  """Issue 24: scipy.stats.qmc replaces the hand-written design by default; a config that
  says design = "maximin" draws exactly the former points (its history reproduces)."""
  sob = design.points("sobol", np.random.default_rng(0), 16, 3)
  for j in range(3):  # 16 = 2^4 scrambled Sobol points: one in each sixteenth per axis
    assert sorted(np.floor(sob[:, j] * 16).astype(int)) == list(range(16))
  assert np.array_equal(design.points("maximin", np.random.default_rng([5, 0]), 6, 2),
                        design.maximin_lhs(np.random.default_rng([5, 0]), 6, 2))
  with pytest.raises(ValueError, match="design"):
    design.points("grid", np.random.default_rng(0), 4, 2)


def test_latin_hypercube_has_one_point_per_stratum():
  pts = design.maximin_lhs(np.random.default_rng(0), 9, 3)
  for j in range(3):
    assert sorted(np.floor(pts[:, j] * 9).astype(int)) == list(range(9))
  assert design.min_distance(pts) > 0.0


def _write(tmp_path: Path, body: str) -> Path:
  path = tmp_path / "cal.toml"
  path.write_text(body, encoding="utf-8")
  return path


TINY = """name = "tiny"
robot = "peg"
duration = 0.3
maze = "l_corner"
starts = 1
candidates = 2
batch = 1
[factors]
friction = [0.3, 0.5]
latency = [0.0, 10.0]
"""


@pytest.mark.parametrize("edit, field", [
    ("[factors]\nk_max = [300.0, 1000.0]\n", "factors.k_max"),   # the method, not physics
    ("[factors]\nfriction = [0.5, 0.5]\n", "factors.friction"),  # empty range
    ("[factors]\nfriction = [0.0, 0.5]\n", "factors.friction"),  # MuJoCo would not honour it
    ("[factors]\nlatency = [0.0, 99.0]\n", "factors.latency"),   # past the delay line
    ("[factors]\narc_scale = [0.5, 3.0]\n", "factors.arc_scale"),  # no valid maze 1 member
    ("[factors]\nwobble = [0.0, 1.0]\n", "factors.wobble"),
    ('scene = "nowhere.toml"\n[factors]\nfriction = [0.3, 0.5]\n', "scene"),
])
def test_bad_configs_fail_before_compute_in_one_line(tmp_path, capsys, edit, field):
  path = _write(tmp_path, 'name = "bad"\nmaze = "maze1"\n' + edit)
  out = tmp_path / "out"
  assert cli.main(["calibrate", str(path), "--out", str(out)]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and f": {field}:" in err[0] or f"{path}: {field}" in err[0], err
  assert not out.exists()


@pytest.mark.slow  # about 50 s of CPU (one compile, three batches)
def test_tiny_calibration_writes_history_resumes_and_writes_a_scene(tmp_path):
  config = cal.load(_write(tmp_path, TINY))
  out = tmp_path / "out"
  first = calibrate_run.run(config, out, max_batches=1)  # "killed" after the baseline
  assert not first["complete"]
  lines = (out / "history.csv").read_text(encoding="utf-8").splitlines()
  assert len(lines) == 2 and lines[0].split(",") == list(cal.history_columns(config))
  res = calibrate_run.run(config, out)
  after = (out / "history.csv").read_text(encoding="utf-8").splitlines()
  assert res["complete"] and after[:2] == lines and len(after) == 1 + 1 + 2
  hist = results_lib.read_table(out / "history.csv")
  assert list(hist["candidate"]) == [-1, 0, 1]
  assert np.all((hist["friction"][1:] >= 0.3) & (hist["friction"][1:] <= 0.5))
  assert np.all(hist["latency"][1:] == np.round(hist["latency"][1:]))
  again = calibrate_run.run(config, out)  # nothing left: no new rows
  assert (out / "history.csv").read_text(encoding="utf-8").splitlines() == after
  scene = scenes.load(out / "scene.toml")  # loadable by run, sweep and tune (--scene)
  best = int(np.argmin(hist["distance"]))
  assert again["best"]["distance"] == hist["distance"][best]
  if best > 0:
    assert dict(scene.world)["friction"] == pytest.approx(hist["friction"][best])
  assert "tiny" in (out / "report.md").read_text(encoding="utf-8")
  other = cal.load(_write(tmp_path, TINY.replace("starts = 1", "starts = 2")))
  with pytest.raises(Exception, match="another config"):
    calibrate_run.run(other, out)


def test_scene_presets_load_and_merge_where_the_config_is_silent(tmp_path):
  from mjx_explorer import user_input
  from mjx_explorer.study import configs, sweep, tune
  root = Path(__file__).resolve().parents[1]
  for name in ("nominal", "calibrated"):
    scenes.load(root / "scenes" / f"{name}.toml")
  s = scenes.parse({"world": {"friction": 0.3, "channel_width": 0.044},
                    "params": {"latency": 5.0, "noise_std": 0.1}}, "s.toml")
  data = user_input.read_toml(root / "examples" / "sweep_small.toml")
  c = configs.parse_sweep(scenes.sweep_data(data, s), "x.toml")
  assert c.channel_width == (0.044, 0.044) and dict(c.params)["latency"] == 5.0
  assert c.friction == tuple(data["world"]["friction"])  # the config's own range wins
  p = sweep.plan(c)[0]
  assert p.instance.channel_width == 0.044 and p.values["latency"] == 5.0
  t = configs.parse_tune(scenes.tune_data(user_input.read_toml(root / "examples" / "tune_small.toml"), s), "t.toml")
  assert dict(t.world)["friction"] == 0.3 and dict(t.base)["latency"] == 5.0
  inst = scenes.apply_instance(instances_lib_instance(), s)
  assert inst.friction == 0.3 and inst.channel_width == 0.044


def instances_lib_instance():
  from mjx_explorer.study import instances
  return instances.Instance("maze1")


@pytest.mark.parametrize("data, field", [
    ({"world": {"wobble": 1.0}}, "world.wobble"), ({"world": {"solimp_dmin": 2.0}}, "world.solimp_dmin"),
    ({"params": {"k_max": 500.0}}, "params.k_max"), ({"params": {"latency": -2.0}}, "params.latency"),
    ({"extra": 1}, "extra")])
def test_bad_scene_presets_name_the_field(data, field):
  with pytest.raises(user_error(), match=f"^s.toml: {field}:"):
    scenes.parse(data, "s.toml")


def user_error():
  from mjx_explorer.user_input import UserError
  return UserError
