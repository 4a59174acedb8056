"""The screws' own mass and floor friction (issue 24, ledger H12: ``maze.Clutter.mass`` and
``friction``, ``scene.screw_fields``): bounds in one line naming file and field, the MJX
per-instance fields equal to MuJoCo C's compile of the same screw, a maze without them the
model of before, the screw-wall contact on, the dense maze file what its script writes, and
a heavier or rougher screw pushing back harder on the floating peg (one compiled program)."""

import dataclasses

import mujoco
import numpy as np
import pytest

import peg_batch
from mjx_explorer import cli
from mjx_explorer import params as params_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import limits
from mjx_explorer.world import maze as maze_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import catalog

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _screw(**extra) -> maze_lib.Maze:
  base = maze_lib.load_shipped("maze1_cluttered")
  return dataclasses.replace(
      base, clutter=tuple(dataclasses.replace(c, **extra) for c in base.clutter))


@pytest.mark.parametrize("extra, field, message", [
    ("mass = 0.0", "clutter[0].mass", "must be > 0.0005 kg"),
    ("mass = 5.0", "clutter[0].mass", "must be <= 0.1 kg"),
    ("mass = -1e-3", "clutter[0].mass", "must be > 0.0005 kg"),
    ("friction = 0.0", "clutter[0].friction", "must be > 0 ("),
    ("friction = 3.0", "clutter[0].friction", "must be <= 2 ("),
    ('friction = "x"', "clutter[0].friction", "must be a finite number"),
    ("mass = nan", "clutter[0].mass", "must be a finite number"),
])
def test_bad_screw_values_are_one_line_naming_file_and_field(tmp_path, capsys, extra, field,
                                                              message):
  path = tmp_path / "m.toml"
  path.write_text(peg_batch.STRAIGHT.format(extra=extra))
  code = cli.main(["validate", str(path)])
  err = capsys.readouterr().err
  assert code == 2, err
  assert err.count("\n") == 1 and err.endswith("\n") and "Traceback" not in err, err
  assert f"{path}: {field}: {message}" in err, err
  # and a run with it fails the same way, before any compute
  assert cli.main(["run", "--robot", "peg", "--maze", str(path), "--out",
                   str(tmp_path / "out")]) == 2
  assert f"{path}: {field}: {message}" in capsys.readouterr().err
  assert not (tmp_path / "out").exists()


def test_limits_bounds_and_none():
  assert limits.screw_mass_problem(None) is None and limits.screw_friction_problem(None) is None
  assert limits.screw_mass_problem(0.005) is None and limits.screw_friction_problem(0.4) is None
  assert limits.screw_mass_problem(0.1) is None and limits.screw_mass_problem(0.1001)
  assert limits.screw_mass_problem(0.0005) and limits.screw_friction_problem(2.0) is None


def test_a_maze_with_the_fields_round_trips_and_one_without_keeps_its_text():
  m = _screw(mass=0.004, friction=0.35)
  text = maze_lib.to_toml(m)
  assert "mass = 0.004" in text and "friction = 0.35" in text
  assert maze_lib.parse(__import__("tomllib").loads(text), m.source) == m
  plain = maze_lib.load_shipped("maze1_cluttered")
  assert "mass" not in maze_lib.to_toml(plain) and "friction" not in maze_lib.to_toml(plain)
  assert np.isnan(maze_lib.build(plain).clutter_body).all()
  np.testing.assert_array_equal(maze_lib.build(m).clutter_body, [[0.004, 0.35]] * 4)


@pytest.mark.parametrize("robot", ["peg", "panda"])
def test_screw_fields_equal_mujoco_c_compiling_the_same_screws(robot):
  """Oracle: MuJoCo C compiling the maze's screw (mass on the geom, frictionloss on the
  joints, ``scene.c_model``) gives the mass, inertia, invweights and drag that
  ``screw_fields`` writes into the per-instance MJX model; drag = mu m g per slide."""
  cfg = scene_lib.SceneConfig(robot=robot, n_walls=40, n_clutter=5)
  m = _screw(mass=0.006, friction=0.3, radius=0.0025, length=0.02)
  m = dataclasses.replace(m, clutter=m.clutter[:3] + (dataclasses.replace(
      m.clutter[3], mass=None, friction=None),))  # one model screw among the maze's own
  world = scene_lib.make_world(cfg, maze_lib.build(m))
  cm = scene_lib.c_model(cfg, world)
  mc = scene_lib.model(cfg)
  idx = scene_lib.ids(cfg)
  for f in ("body_mass", "body_inertia", "body_subtreemass", "body_invweight0"):
    np.testing.assert_allclose(getattr(world, f), getattr(cm, f), rtol=1e-9, err_msg=f)
  for f in ("dof_frictionloss", "dof_invweight0"):
    np.testing.assert_allclose(getattr(world, f), getattr(cm, f), rtol=1e-9, err_msg=f)
  b0, b3, b4 = idx.screw_bodies[0], idx.screw_bodies[3], idx.screw_bodies[4]
  dof = mc.body_dofadr[b0]
  assert world.body_mass[b0] == 0.006
  np.testing.assert_allclose(world.dof_frictionloss[dof:dof + 2], 0.3 * 0.006 * 9.81)
  assert world.dof_frictionloss[dof + 2] == pytest.approx(0.3 * 0.006 * 9.81 * 0.25 * 0.02)
  for b in (b3, b4):  # a screw without the fields and an unused slot: the model's mass, drag
    assert world.body_mass[b] == mc.body_mass[b] == scene_lib.SCREW_MASS
    d = mc.body_dofadr[b]
    np.testing.assert_array_equal(world.dof_frictionloss[d:d + 3], mc.dof_frictionloss[d:d + 3])
  np.testing.assert_array_equal(world.body_inertia[b4], mc.body_inertia[b4])  # unused: all
  assert world.body_inertia[b3][0] < mc.body_inertia[b3][0]  # its own smaller capsule


def test_a_maze_without_the_fields_is_the_model_of_before():
  """No screw slots: no screw fields, so the per-instance model and its program are those of
  before they existed. Screws without mass or friction: exactly the model's values."""
  plain = scene_lib.make_world(scene_lib.SceneConfig(robot="peg", n_walls=8),
                               catalog.geometry("l_corner"))
  assert all(getattr(plain, f) is None for f in scene_lib.SCREW_FIELDS)
  m = scene_lib.put_model(scene_lib.SceneConfig(robot="peg", n_walls=8))
  assert set(scene_lib._fields_of(plain)) == set(scene_lib.MODEL_FIELDS)
  axes = scene_lib.model_in_axes(m, plain)
  assert axes.body_mass is None and axes.geom_pos == 0
  cfg = scene_lib.SceneConfig(robot="peg", n_walls=40, n_clutter=4)
  w = scene_lib.make_world(cfg, catalog.geometry("maze1_cluttered"))
  mc = scene_lib.model(cfg)
  for f in scene_lib.SCREW_FIELDS:
    np.testing.assert_array_equal(getattr(w, f), getattr(mc, f), err_msg=f)
  assert scene_lib.model_in_axes(scene_lib.put_model(cfg), w).body_mass == 0


@pytest.mark.parametrize("wall_geom", ["box", "capsule"])
def test_screws_lie_flat_and_meet_box_walls_not_capsule_rods(wall_geom):
  """The screw capsule's axis is horizontal (it lies on the floor); it collides with the peg,
  the walls and the other screws by its bits, and a screw moved into a wall touches a box
  wall but passes under a capsule wall (a rod 15-25 mm above the floor), which is why a
  scene with clutter gets box walls (``instances.scene_for``). MuJoCo C."""
  cfg = scene_lib.SceneConfig(robot="peg", n_walls=40, n_clutter=4, wall_geom=wall_geom)
  idx = scene_lib.ids(cfg)
  mc = scene_lib.model(cfg)
  collides = lambda a, b: bool(mc.geom_contype[a] & mc.geom_conaffinity[b]
                               or mc.geom_contype[b] & mc.geom_conaffinity[a])
  s0, s1 = idx.screw_geoms[:2]
  assert collides(s0, idx.peg_geom) and collides(s0, s1)
  assert all(collides(s0, w) for w in idx.wall_geoms)
  world = scene_lib.make_world(cfg, maze_lib.build(_screw(mass=0.005, friction=0.4)))
  cm = scene_lib.c_model(cfg, world)
  d = mujoco.MjData(cm)
  d.qpos[:] = world.qpos0
  mujoco.mj_forward(cm, d)
  axis = d.geom_xmat[s0].reshape(3, 3)[:, 2]
  assert abs(axis[2]) < 1e-12  # flat
  pairs = lambda: {tuple(sorted((int(c.geom1), int(c.geom2)))) for c in d.contact[:d.ncon]}
  assert not any(s0 in p for p in pairs())  # clear of everything at the start
  dof = cm.body_dofadr[idx.screw_bodies[0]]
  d.qpos[cm.jnt_qposadr[cm.dof_jntid[dof]]] += 0.03  # 3 cm across (+x): into the right wall
  mujoco.mj_forward(cm, d)
  walls = [p for p in pairs() if s0 in p and (set(p) - {s0}) & set(idx.wall_geoms)]
  assert bool(walls) == (wall_geom == "box"), pairs()


def test_a_scene_with_clutter_gets_box_walls():
  pick = lambda maze, **o: instances_lib.scene_for([instances_lib.Instance(maze)], robot="peg",
                                                   **o).wall_geom
  assert pick("maze1") == "capsule" and pick("maze1_cluttered") == "box"
  assert pick("maze1_cluttered_dense") == "box"
  assert pick("maze1_cluttered", wall_geom="capsule") == "capsule"


def test_the_dense_maze_file_is_what_its_script_writes():
  from mjx_explorer.study import dense_clutter as mod
  assert (ROOT / "mazes/maze1_cluttered_dense.toml").read_text() == mod.text()
  m = maze_lib.load_shipped("maze1_cluttered_dense")
  assert len(m.clutter) == 20 and all(c.friction == 0.4 for c in m.clutter)
  assert all(0.002 < c.mass < 0.009 for c in m.clutter)
  assert mod.mass("M5", 20.0) == pytest.approx(4.43e-3, rel=1e-2)  # ISO 4762 M5 x 20, steel


def test_a_heavier_or_rougher_screw_pushes_back_harder():
  """The floating peg, high profile, 2 s down a straight channel into a screw lying along it:
  the mean contact force on the peg while it pushes the screw grows with the screw's floor
  drag mu m g (plus the joints' 2 N s/m viscous drag, the same for all)."""
  import tempfile
  cases = {"light": "mass = 0.002\nfriction = 0.3", "heavy": "mass = 0.08\nfriction = 0.3",
           "rough": "mass = 0.002\nfriction = 2.0"}
  with tempfile.TemporaryDirectory() as tmp:
    paths = {}
    for name, extra in cases.items():
      paths[name] = f"{tmp}/{name}.toml"
      __import__("pathlib").Path(paths[name]).write_text(peg_batch.STRAIGHT.format(extra=extra))
    insts = [instances_lib.Instance(paths[n], seed=1) for n in cases]
    b = peg_batch.make(insts, duration=2.0)
  f = peg_batch.contact_trace(b, params_lib.as_arrays(params_lib.make("high")))[1]
  push = np.linalg.norm(f[:, 1000:, :2], axis=-1).mean(axis=1)  # the last second
  light, heavy, rough = push
  drag = {n: float(v) for n, v in zip(cases, (0.3 * 0.002, 0.3 * 0.08, 2.0 * 0.002))}
  assert light > 0.0  # it does push the screw
  assert heavy - light == pytest.approx(9.81 * (drag["heavy"] - drag["light"]), rel=0.3), push
  assert rough - light == pytest.approx(9.81 * (drag["rough"] - drag["light"]), rel=0.3), push
