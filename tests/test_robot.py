"""Panda model: DH kinematics, published inertials and limits, MJX against MuJoCo C."""

import jax
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_explorer.world import robot
from mjx_explorer.world import scene

# One xdist worker runs this module: its module-scoped fixture is built once (README).
pytestmark = pytest.mark.xdist_group(__name__)

CFG = scene.SceneConfig(robot="panda", n_walls=2)


@pytest.fixture(scope="module")
def mc():
  return scene.model(CFG)


def _body(mc, name):
  return mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_BODY, name)


def test_flange_at_q0(mc):
  d = mujoco.MjData(mc)
  mujoco.mj_kinematics(mc, d)
  np.testing.assert_allclose(d.xpos[_body(mc, "flange")], [0.088, 0.0, 0.926], atol=1e-9)
  np.testing.assert_allclose(d.xmat[_body(mc, "flange")].reshape(3, 3), np.diag([1, -1, -1]),
                             atol=1e-9)


def test_fk_matches_dh_formula_at_random_q(mc):
  d = mujoco.MjData(mc)
  rng = np.random.default_rng(0)
  for _ in range(20):
    q = rng.uniform(mc.jnt_range[:7, 0], mc.jnt_range[:7, 1])
    d.qpos[:7] = q
    mujoco.mj_kinematics(mc, d)
    t = robot.dh_forward(q)
    np.testing.assert_allclose(d.xpos[_body(mc, "flange")], t[:3, 3], atol=1e-9)
    np.testing.assert_allclose(d.xmat[_body(mc, "flange")].reshape(3, 3), t[:3, :3], atol=1e-9)


def test_published_inertials_limits_and_actuators(mc):
  for i, (mass, com, inertia) in enumerate(robot.INERTIALS):
    b = _body(mc, f"link{i + 1}")
    assert mc.body_mass[b] == pytest.approx(mass)
    np.testing.assert_allclose(mc.body_ipos[b], com, atol=1e-12)
    # Principal moments of the published full inertia tensor.
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    np.testing.assert_allclose(np.sort(mc.body_inertia[b]), np.sort(np.linalg.eigvalsh(tensor)),
                               rtol=1e-6)
  np.testing.assert_allclose(mc.jnt_range[:7, 0], robot.Q_MIN)
  np.testing.assert_allclose(mc.jnt_range[:7, 1], robot.Q_MAX)
  np.testing.assert_allclose(mc.actuator_ctrlrange[:, 1], robot.TAU_MAX)
  assert all(mc.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)
  assert mc.opt.timestep == 0.001


def test_peg_is_the_paper_peg_and_the_only_colliding_robot_geom(mc):
  peg = mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_GEOM, "peg")
  assert mc.geom_type[peg] == mujoco.mjtGeom.mjGEOM_CAPSULE
  radius, half = mc.geom_size[peg, :2]
  assert 2 * radius == pytest.approx(0.030)
  assert 2 * (radius + half) == pytest.approx(0.055)
  walls = [mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_GEOM, f"wall{i}") for i in range(2)]
  robot_geoms = [g for g in range(mc.ngeom) if g not in walls]
  for g in robot_geoms:
    for w in walls:
      collide = (mc.geom_contype[g] & mc.geom_conaffinity[w]) or (
          mc.geom_contype[w] & mc.geom_conaffinity[g])
      assert bool(collide) == (g == peg), mujoco.mj_id2name(mc, mujoco.mjtObj.mjOBJ_GEOM, g)


def test_mjx_matches_mujoco_c_kinematics_and_jacobians(mc):
  m = mjx.put_model(mc)
  site = mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_SITE, "tcp")
  peg_body = _body(mc, "peg")

  @jax.jit
  def fk(q):
    d = mjx.make_data(m).replace(qpos=q)
    d = mjx.kinematics(m, d)
    d = mjx.com_pos(m, d)
    jacp, jacr = mjx.jac(m, d, d.site_xpos[site], peg_body)
    return d.xpos, d.xmat, d.site_xpos[site], jacp, jacr

  rng = np.random.default_rng(1)
  dc = mujoco.MjData(mc)
  for _ in range(5):
    q = rng.uniform(mc.jnt_range[:, 0], mc.jnt_range[:, 1])
    dc.qpos[:] = q
    mujoco.mj_kinematics(mc, dc)
    mujoco.mj_comPos(mc, dc)
    jacp_c, jacr_c = np.zeros((3, mc.nv)), np.zeros((3, mc.nv))
    mujoco.mj_jacSite(mc, dc, jacp_c, jacr_c, site)
    xpos, xmat, sx, jacp, jacr = fk(q.astype(np.float32))
    np.testing.assert_allclose(xpos, dc.xpos, atol=2e-5)
    np.testing.assert_allclose(xmat, dc.xmat.reshape(-1, 3, 3), atol=2e-5)
    np.testing.assert_allclose(sx, dc.site_xpos[site], atol=2e-5)
    np.testing.assert_allclose(np.asarray(jacp).T, jacp_c, atol=2e-5)
    np.testing.assert_allclose(np.asarray(jacr).T, jacr_c, atol=2e-5)


def test_ik_reaches_a_vertical_peg_pose():
  target = np.array([0.5, -0.1, 0.13])
  q = scene.solve_ik(CFG, target)
  mc = scene.model(CFG)
  d = mujoco.MjData(mc)
  d.qpos[:7] = q
  mujoco.mj_kinematics(mc, d)
  site = mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_SITE, "tcp")
  np.testing.assert_allclose(d.site_xpos[site], target, atol=1e-4)
  np.testing.assert_allclose(d.site_xmat[site].reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-4)
  assert np.all(q >= mc.jnt_range[:7, 0]) and np.all(q <= mc.jnt_range[:7, 1])
  with pytest.raises(ValueError, match="reach"):
    scene.solve_ik(CFG, np.array([1.5, 0.0, 0.13]))
