"""The peg's collision shape (``scene.SceneConfig.peg``, the sweep key ``peg``): the capsule
of every earlier run, or the paper's flat-ended 30 x 55 mm cylinder as a convex prism mesh
(world/robot.py; docs/FIDELITY.md H12).

Against a heavy screw (100 g at floor friction 2: 1.96 N of drag) lying across a straight
channel, the floating peg held 2 mm above the floor meets the screw's top with the capsule's
rounded end, which turns part of the push into a lift (the peg climbs it, mm high), and with
the prism's vertical side, which meets it level and pushes it along at its drag.
"""

from __future__ import annotations

import jax
import mujoco
import numpy as np
import pytest

import one_line
import peg_batch
import scene_options
from mjx_explorer import cli
from mjx_explorer import params as params_lib
from mjx_explorer.study import configs
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import sweep
from mjx_explorer.world import robot as robot_lib
from mjx_explorer.world import scene as scene_lib


def test_the_prism_is_the_papers_cylinder_in_the_compiled_model():
  """Flats PEG_RADIUS from the axis (the 30 mm diameter), 55 mm end to end, as MuJoCo
  compiles the mesh (NumPy vertices against the model's)."""
  v = robot_lib.prism_vertices()
  flats = np.cos(np.pi / robot_lib.PRISM_SIDES) * np.linalg.norm(v[:, :2], axis=1)
  np.testing.assert_allclose(flats, robot_lib.PEG_RADIUS, rtol=1e-12)
  m = mujoco.MjModel.from_xml_string(scene_lib.mjcf(scene_lib.SceneConfig(robot="peg", peg="prism")))
  g = m.geom("peg")
  assert g.type[0] == mujoco.mjtGeom.mjGEOM_MESH
  verts = m.mesh_vert[m.mesh_vertadr[g.dataid[0]]:][:m.mesh_vertnum[g.dataid[0]]]
  assert np.ptp(verts[:, 2]) == pytest.approx(2 * (robot_lib.PEG_RADIUS + robot_lib.PEG_HALF_LENGTH),
                                              rel=1e-6)
  capsule = mujoco.MjModel.from_xml_string(scene_lib.mjcf(scene_lib.SceneConfig(robot="peg")))
  assert capsule.geom("peg").type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE and capsule.nmesh == 0


def _screw_maze(tmp_path):
  path = tmp_path / "screw.toml"
  path.write_text(peg_batch.STRAIGHT.format(extra="mass = 0.1\nfriction = 2.0")
                  .replace("radius = 0.004", "radius = 0.003").replace("angle = 0.0", "angle = 90.0"))
  return instances_lib.Instance(str(path), seed=1)


def _pushed_in_c(inst, shape: str, push: float = 3.0, steps: int = 1200):
  """MuJoCo C, the floating peg's own model: a constant push along the channel, z held at
  the start height by a PD force on top of the peg's weight (k 1000 N/m, like the high
  profile). Returns the peg's height rise (m) and the largest vertical contact force (N)."""
  config = instances_lib.scene_for([inst], robot="peg", peg=shape)
  world = jax.tree_util.tree_map(lambda x: np.asarray(x[0]),
                                 instances_lib.worlds(config, [inst]))
  m = scene_lib.c_spec(config, world).compile()
  d = mujoco.MjData(m)
  d.qpos[:] = world.qpos0
  mujoco.mj_forward(m, d)
  z0, weight = d.qpos[2], float(m.body_subtreemass[m.body("carriage").id]) * 9.81
  peg = m.geom("peg").id
  rise, lift, f6 = 0.0, 0.0, np.zeros(6)
  for _ in range(steps):
    d.ctrl[:] = (0.0, push, weight + 1000.0 * (z0 - d.qpos[2]) - 60.0 * d.qvel[2])
    mujoco.mj_step(m, d)
    rise = max(rise, d.qpos[2] - z0)
    for i in range(d.ncon):
      if peg in (d.contact[i].geom1, d.contact[i].geom2):
        mujoco.mj_contactForce(m, d, i, f6)
        lift = max(lift, abs(float((d.contact[i].frame[:3] * f6[0])[2])))
  return rise, lift


def test_in_mujoco_c_the_capsule_climbs_a_screw_the_prism_meets_level(tmp_path):
  inst = _screw_maze(tmp_path)
  (c_rise, c_lift), (p_rise, p_lift) = (_pushed_in_c(inst, s) for s in ("capsule", "prism"))
  assert c_rise > 1e-3 and c_lift > 1.0, (c_rise, c_lift)
  assert p_rise < 2e-4 and p_lift < 0.1, (p_rise, p_lift)


@pytest.mark.slow  # covered fast by the MuJoCo C test above (same model, scene.c_spec)
def test_the_capsule_rides_up_a_screw_the_prism_meets_level_in_the_explorer(tmp_path):
  """The closed loop (MJX, high profile, 1.2 s): the capsule rises and feels a vertical
  contact force; the prism stays level and pushes the screw along at its drag."""
  inst = _screw_maze(tmp_path)
  p = params_lib.as_arrays(params_lib.make("high"))
  out = {}
  for shape in robot_lib.PEG_SHAPES:
    b = peg_batch.make([inst], duration=1.2, peg=shape)
    assert b.cfg.scene.peg == shape
    x, f = peg_batch.contact_trace(b, p)
    out[shape] = (x[0, :, 2].max() - x[0, :100, 2].mean(), np.abs(f[0, :, 2]).max(),
                  np.linalg.norm(f[0, 900:, :2], axis=-1).mean())  # the last 0.3 s
  rise, lift, push = zip(*(out[s] for s in ("capsule", "prism")))
  assert rise[0] > 1e-3 and lift[0] > 1.0, out  # the capsule climbs the screw
  assert abs(rise[1]) < 1e-4 and lift[1] < 0.05, out  # the prism's side meets it level
  assert push[1] == pytest.approx(2.0 * 0.1 * 9.81, rel=0.15), out  # pushed at its drag


def test_a_sweep_config_reaches_the_scene_and_refuses_an_unknown_shape(tmp_path, capsys):
  text = ('instances = 2\nrobot = "peg"\nduration = 1.0\npeg = "{peg}"\n'
          '[world]\nmazes = ["l_corner"]\n')
  good = tmp_path / "good.toml"
  good.write_text(text.format(peg="prism"))
  config = configs.load_sweep(good)
  assert config.peg == "prism" and config.to_dict()["peg"] == "prism"
  planned = sweep.plan(config)
  assert sweep.scene_config(config, planned).peg == "prism"
  assert "peg" not in configs.load_sweep(scene_options.write_config(tmp_path, text.replace('peg = "{peg}"\n', ""))).to_dict()
  bad = scene_options.write_config(tmp_path, text.format(peg="cone"))
  one_line.assert_one_line(cli.main, ["sweep", str(bad), "--out", str(tmp_path / "o")], "peg", capsys)
  assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("shape", robot_lib.PEG_SHAPES)
def test_the_manifest_records_the_shape_and_a_replay_compiles_it(shape, tmp_path):
  """sweep.json holds the peg shape only where it is not the capsule (manifests of earlier
  sweeps stay as they were), and the replay's scene is the sweep's."""
  from mjx_explorer.study import replay  # noqa: PLC0415
  from mjx_explorer.study import results  # noqa: PLC0415
  text = (f'instances = 2\nrobot = "peg"\nduration = 1.0\npeg = "{shape}"\n'
          '[world]\nmazes = ["l_corner"]\n')
  config = configs.load_sweep(scene_options.write_config(tmp_path, text))
  scene = sweep.scene_config(config, sweep.plan(config))
  man = results.manifest(config, scene)
  assert ("peg" in man["scene"]) is (shape != "capsule")
  assert replay.scene_of(man, config) == scene


def test_run_takes_the_shape_and_refuses_an_unknown_one(tmp_path, capsys, monkeypatch):
  one_line.assert_one_line(cli.main, ["run", "--robot", "peg", "--peg", "cone",
                                      "--out", str(tmp_path / "o")], "--peg", capsys)
  assert not (tmp_path / "o").exists()
  seen = scene_options.run_scene_options(
      ["--robot", "peg", "--peg", "prism", "--maze", "l_corner", "--no-plot", "--quiet",
       "--out", str(tmp_path / "p")], monkeypatch)
  assert seen["peg"] == "prism" and seen["robot"] == "peg"
