"""The friction cone (``SceneConfig.cone``; docs/FIDELITY.md H15, M15).

MuJoCo C is the oracle of MJX's one step: the Panda's peg pressed 2 mm into the floor and
sliding over it, ``mjx.forward`` against ``mj_forward`` from the same state. Under the
elliptic cone they agree to float32 rounding; under MuJoCo's default pyramidal cone they
do not, because the two engines give the floor contact different tangent frames and the
pyramid's friction limit depends on the slip's direction in that frame. The second half of
the assertion is the witness that the state is one where the cone matters.
"""

import jax
import mujoco
import numpy as np
import pytest
from mujoco import mjx

import one_line
import scene_options
from mjx_explorer import cli
from mjx_explorer.study import configs
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import scene as scene_lib

SLIDES = {"diagonal": (0.03, 0.02, 0.0), "x": (0.03, 0.0, 0.0)}
"""TCP velocities (m/s) of the sliding states, in the maze plane."""
ITERATIONS = 100
"""Solver iterations of the one-step comparison: both engines converged (at the scenes' 4,
from a zero warm start, the elliptic cone's Newton iterates have not converged and differ)."""


def _pressed_state(cone: str):
  """(C model, C data) of the Panda on maze 1 with the peg 2 mm into the floor, at rest."""
  inst = [instances_lib.Instance("maze1", floor_gap=-0.0035, friction=0.3, seed=1)]
  sc = instances_lib.scene_for(inst, robot="panda", cone=cone)
  w = jax.tree_util.tree_map(lambda x: np.asarray(x[0]), instances_lib.worlds(sc, inst))
  mc = scene_lib.c_model(sc, w)
  mc.opt.iterations, mc.opt.ls_iterations = ITERATIONS, ITERATIONS // 2
  d = mujoco.MjData(mc)
  d.qpos[:], d.ctrl[:len(w.ctrl0)] = w.qpos0, w.ctrl0
  mujoco.mj_forward(mc, d)
  site = mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_SITE, "tcp")
  jac = np.zeros((3, mc.nv))
  for _ in range(40):  # lower the tcp until the peg is 2 mm into the floor
    if d.ncon and min(c.dist for c in d.contact[:d.ncon]) < -0.002:
      break
    mujoco.mj_jacSite(mc, d, jac, None, site)
    d.qpos[:] += np.linalg.pinv(jac) @ np.array([0.0, 0.0, -0.001])
    mujoco.mj_forward(mc, d)
  return mc, d, site


def _one_step(cone: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
  """Per slide: (C's qacc, MJX's qacc) of the arm from the same sliding state."""
  mc, d, site = _pressed_state(cone)
  floor = mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_GEOM, "floor")
  m = mjx.put_model(mc)
  fwd = jax.jit(mjx.forward)
  jac = np.zeros((3, mc.nv))
  mujoco.mj_jacSite(mc, d, jac, None, site)
  out = {}
  for name, v in SLIDES.items():
    d.qvel[:] = np.linalg.pinv(jac) @ np.array(v)
    d.qacc_warmstart[:] = 0.0
    mujoco.mj_forward(mc, d)
    assert any(floor in (c.geom1, c.geom2) and c.dist < -0.001 for c in d.contact[:d.ncon])
    dm = mjx.make_data(m).replace(qpos=d.qpos.astype(np.float32),
                                  qvel=d.qvel.astype(np.float32),
                                  ctrl=d.ctrl.astype(np.float32))
    out[name] = (d.qacc[:7].copy(), np.asarray(fwd(m, dm).qacc)[:7])
  return out


@pytest.fixture(scope="module")
def steps():
  return {cone: _one_step(cone) for cone in scene_lib.CONES}


def test_elliptic_cone_mjx_matches_mujoco_c_sliding_on_the_floor(steps):
  for name, (c, m) in steps["elliptic"].items():
    np.testing.assert_allclose(m, c, atol=1e-3, rtol=0, err_msg=name)


def test_pyramidal_cone_mjx_and_mujoco_c_part_sliding_on_the_floor(steps):
  """The witness (and the difference docs/FIDELITY.md H15 reports): under the pyramid the
  engines' one step differs by far more than rounding. If an MJX release aligns its frames
  with C's, this fails, and H15's account must be revisited."""
  worst = max(np.abs(c - m).max() for c, m in steps["pyramidal"].values())
  assert worst > 0.05, worst


def test_the_cone_changes_the_simulation(steps):
  """The field is in force: MuJoCo C's own step differs between the cones (the pyramid's
  friction limit is not the circle's), and the model carries the choice."""
  c_pyr, c_ell = steps["pyramidal"]["diagonal"][0], steps["elliptic"]["diagonal"][0]
  assert np.abs(c_pyr - c_ell).max() > 0.1
  for cone, want in (("pyramidal", mujoco.mjtCone.mjCONE_PYRAMIDAL),
                     ("elliptic", mujoco.mjtCone.mjCONE_ELLIPTIC)):
    mc = scene_lib.model(scene_lib.SceneConfig(robot="peg", n_walls=8, cone=cone))
    assert mc.opt.cone == want
    assert int(mjx.put_model(mc).opt.cone) == int(want)


BASE = 'instances = 2\nrobot = "peg"\nduration = 1.0\n[world]\nmazes = ["l_corner"]\n'


def test_a_sweep_config_carries_the_cone_to_the_scene_manifest_and_replay(tmp_path, capsys,
                                                                          monkeypatch):
  from mjx_explorer.study import replay  # noqa: PLC0415
  from mjx_explorer.study import results  # noqa: PLC0415
  from mjx_explorer.study import sweep  # noqa: PLC0415
  plain = configs.load_sweep(scene_options.write_config(tmp_path, BASE))
  assert plain.cone == "pyramidal" and "cone" not in plain.to_dict()  # earlier hashes hold
  ell = configs.load_sweep(scene_options.write_config(tmp_path, 'cone = "elliptic"\n' + BASE))
  assert ell.to_dict()["cone"] == "elliptic" and ell.hash != plain.hash
  for config in (plain, ell):
    scene = sweep.scene_config(config, sweep.plan(config))
    assert scene.cone == config.cone
    man = results.manifest(config, scene)
    assert ("cone" in man["scene"]) is (config.cone != "pyramidal")
    # which elliptic Hessian MJX used, only where the cone is elliptic
    assert man.get("engine") == ({"elliptic_hessian": "per-contact"}
                                 if config.cone == "elliptic" else None)
    assert replay.scene_of(man, config) == scene
  monkeypatch.setattr(results.scene_lib, "ELLIPTIC_HESSIAN", False)  # MJX_EXPLORER_STOCK_ELLIPTIC=1
  assert results.manifest(ell, sweep.scene_config(ell, sweep.plan(ell)))["engine"] == {
      "elliptic_hessian": "mjx"}
  bad = scene_options.write_config(tmp_path, 'cone = "round"\n' + BASE)
  one_line.assert_one_line(cli.main, ["sweep", str(bad), "--out", str(tmp_path / "o")], "cone",
                           capsys)
  assert not (tmp_path / "o").exists()


def test_run_takes_the_cone_and_refuses_an_unknown_one(tmp_path, capsys, monkeypatch):
  one_line.assert_one_line(cli.main, ["run", "--robot", "peg", "--cone", "round",
                                      "--out", str(tmp_path / "o")], "--cone", capsys)
  seen = scene_options.run_scene_options(
      ["--robot", "peg", "--cone", "elliptic", "--maze", "l_corner", "--no-plot", "--quiet",
       "--out", str(tmp_path / "p")], monkeypatch)
  assert seen["cone"] == "elliptic"


def test_the_benchmark_takes_the_cone(monkeypatch, capsys):
  from mjx_explorer.study import benchmark  # noqa: PLC0415
  assert benchmark.parse_args(["--cone", "elliptic"]).cone == "elliptic"
  assert one_line.exit_code(benchmark.parse_args, ["--cone", "round"]) == 2
  assert "--cone" in capsys.readouterr().err
  seen = scene_options.scene_options_of(
      lambda: benchmark.Scene("peg", "capsule", ["l_corner"], 10, False, cone="elliptic"),
      monkeypatch)
  assert seen["cone"] == "elliptic"


def test_the_c_backend_benchmark_takes_the_cone(monkeypatch, capsys):
  """``bench_backend_c --cone``: the benchmark's scene under the cone asked for (the MJX rows
  use it, and the C backend's models are compiled from it: ``c_config``)."""
  from mjx_explorer.study import bench_backend_c  # noqa: PLC0415
  args = bench_backend_c.parse_args(["--robot", "peg", "--mazes", "l_corner", "--steps", "10",
                                     "--cone", "elliptic"])
  assert one_line.exit_code(bench_backend_c.parse_args, ["--cone", "round"]) == 2
  assert "--cone" in capsys.readouterr().err
  seen = scene_options.scene_options_of(lambda: bench_backend_c.make_scene(args, 0), monkeypatch)
  assert seen["cone"] == "elliptic"
