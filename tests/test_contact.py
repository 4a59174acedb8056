"""Contact parameters in force: friction, solref, solimp; MJX against MuJoCo C.

The friction oracle: the floating peg pressed into a wall with a known normal force and
dragged along it. While it slides, the tangential constraint force is mu times the normal
one (Coulomb) for the friction the instance asks for. Until session 4 the walls kept
MuJoCo's default friction 1.0, which won MuJoCo's max rule: this test then measures 1.0.
"""

import functools
import inspect

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_explorer.world import contact as contact_lib
from mjx_explorer.world import fields as fields_lib
from mjx_explorer.world import scene
from mjx_explorer.world import catalog

F_NORMAL = 20.0   # N, pushed into the wall
V_DRIVE = 0.08    # m/s, velocity target along the wall
C_DRIVE = 400.0   # N s/m: the drive saturates at the friction force (slides at 0.04-0.075 m/s)
STEPS, SETTLE = 600, 300


def _setup(**contact):
  g = catalog.geometry("l_corner")
  cfg = scene.SceneConfig(robot="peg", n_walls=8)
  world = scene.make_world(cfg, g, **contact)
  along = np.array([*g.entry_dir, 0.0])
  normal = np.array([g.entry_dir[1], -g.entry_dir[0], 0.0])  # towards the right wall
  qpos0 = np.array(world.qpos0, float)
  # Start touching the right wall: half the channel (22.5 mm) less the peg radius (15 mm).
  qpos0[:3] += normal * (0.0225 - 0.015 + 1e-4)
  return cfg, world, along, normal, qpos0


def _drive(qvel, along, normal, xp):
  v = qvel[:3]
  return (F_NORMAL * normal + C_DRIVE * (V_DRIVE - v @ along) * along
          - 100.0 * (v @ normal) * normal + xp.array([0.0, 0.0, 2.0 * 9.81])
          - 200.0 * v[2] * xp.array([0.0, 0.0, 1.0]))


@functools.lru_cache(maxsize=None)
def _slide_program():
  """The sliding scan, compiled once: the instance's contact values reach it as World data
  (arguments, not constants), so every field and value shares one program."""
  m0 = scene.put_model(scene.SceneConfig(robot="peg", n_walls=8))

  def run(w, qpos0, e, n):
    m = scene.with_world(m0, w)

    def body(d, _):
      d = mjx.step(m, d.replace(ctrl=_drive(d.qvel, e, n, jnp)))
      q = d.qfrc_constraint[:3]
      return d, (jnp.abs(q @ e), jnp.abs(q @ n), d.qpos[:3])

    d0 = scene.init_data(m, w)
    d0 = d0.replace(qpos=qpos0.astype(d0.qpos.dtype))
    return jax.lax.scan(body, d0, None, length=STEPS)[1]

  return jax.jit(run)


def _slide_mjx(**contact):
  """(mean |tangential|, mean |normal|) constraint force over the sliding phase, MJX."""
  cfg, world, along, normal, qpos0 = _setup(**contact)
  w = jax.tree_util.tree_map(jnp.asarray, world)
  ft, fn, x = _slide_program()(w, jnp.asarray(qpos0), jnp.asarray(along, jnp.float32),
                               jnp.asarray(normal, jnp.float32))
  return float(ft[SETTLE:].mean()), float(fn[SETTLE:].mean()), np.asarray(x)


def _slide_c(**contact):
  """The same in MuJoCo C, on the scene's C model with the instance compiled in."""
  cfg, world, along, normal, qpos0 = _setup(**contact)
  mc = scene.c_model(cfg, world)
  dc = mujoco.MjData(mc)
  dc.qpos[:] = qpos0
  ft, fn = [], []
  for k in range(STEPS):
    dc.ctrl[:3] = _drive(dc.qvel, along, normal, np)
    mujoco.mj_step(mc, dc)
    if k >= SETTLE:
      ft.append(abs(dc.qfrc_constraint[:3] @ along))
      fn.append(abs(dc.qfrc_constraint[:3] @ normal))
  return float(np.mean(ft)), float(np.mean(fn))


@pytest.mark.parametrize("mu", [0.1, 0.4, 0.8])
def test_tangential_force_is_mu_times_normal_in_mjx_and_c(mu):
  ft, fn, x = _slide_mjx(friction=mu)
  assert fn == pytest.approx(F_NORMAL, rel=0.05)          # pressed with the known force
  assert x[-1] @ np.array([1.0, 0.0, 0.0]) > x[SETTLE, 0] + 0.01  # and sliding
  assert ft / fn == pytest.approx(mu, rel=0.03)
  ft_c, fn_c = _slide_c(friction=mu)
  assert ft_c / fn_c == pytest.approx(mu, rel=0.03)


def test_nominal_friction_is_in_force_for_every_pair():
  """``None`` means contact.FRICTION on every colliding geom, so on every pair (C contact list)."""
  cfg = scene.SceneConfig(robot="peg", n_walls=8, n_clutter=2)
  mc = scene.model(cfg)
  idx = scene.ids(cfg)
  c = list(idx.contact_geoms)
  np.testing.assert_array_equal(mc.geom_friction[c, 0], contact_lib.FRICTION)
  np.testing.assert_array_equal(mc.geom_solref[c], [[contact_lib.SOLREF_TIMECONST, contact_lib.SOLREF_DAMPRATIO]] * len(c))
  np.testing.assert_array_equal(mc.geom_solimp[c], [contact_lib.SOLIMP] * len(c))
  assert np.all(mc.geom_condim[c] == contact_lib.CONDIM)


@pytest.mark.parametrize("contact", [
    {"friction": 0.25},
    {"solref_timeconst": 0.008, "solref_dampratio": 0.6},
])
def test_contact_in_force_reads_the_instance_values_from_mujoco_c(contact):
  cfg, world, along, normal, qpos0 = _setup(**contact)
  mc = scene.c_model(cfg, world)
  dc = mujoco.MjData(mc)
  dc.qpos[:] = qpos0
  dc.qpos[:3] += 2e-4 * normal  # slightly into the wall
  mujoco.mj_forward(mc, dc)
  rows = contact_lib.in_force(mc, dc)
  assert len(rows) == 1
  r = rows[0]
  mu = contact.get("friction", contact_lib.FRICTION)
  np.testing.assert_allclose(r["friction"][:2], [mu, mu])
  np.testing.assert_allclose(r["solref"], [contact.get("solref_timeconst", contact_lib.SOLREF_TIMECONST),
                                           contact.get("solref_dampratio", contact_lib.SOLREF_DAMPRATIO)])
  np.testing.assert_allclose(r["solimp"], contact_lib.SOLIMP)
  assert r["dim"] == contact_lib.CONDIM and r["margin"] == 0.0 and r["cone"] == "mjCONE_PYRAMIDAL"


CONTACT_FIELDS = {"friction": (0.2, 0.8), "solref_timeconst": (0.005, 0.05),
                  "solref_dampratio": (0.3, 1.5), "solimp_dmin": (0.5, 0.95),
                  "solimp_width": (0.0005, 0.01)}


def test_every_contact_field_of_make_world_is_covered_here():
  """A new per-instance contact field must join CONTACT_FIELDS (and so the test below)."""
  assert set(CONTACT_FIELDS) == set(fields_lib.CONTACT_KEYS)
  assert set(CONTACT_FIELDS) == set(fields_lib.contact_values())


@pytest.mark.parametrize("field", sorted(CONTACT_FIELDS))
def test_every_contact_field_changes_the_simulation(field):
  """No dead field: two values of one contact field give different MJX trajectories."""
  lo, hi = CONTACT_FIELDS[field]
  _, fn_lo, x_lo = _slide_mjx(**{field: lo})
  _, fn_hi, x_hi = _slide_mjx(**{field: hi})
  assert np.max(np.abs(x_lo - x_hi)) > 1e-5, field


@pytest.mark.parametrize("contact, field", [
    ({"friction": 0.0}, "friction"), ({"friction": float("nan")}, "friction"),
    ({"solref_timeconst": 0.001}, "solref_timeconst"),  # MuJoCo would raise it to 2 ms
    ({"solref_dampratio": -1.0}, "solref_dampratio"),
    ({"solimp_dmin": 1.0}, "solimp_dmin"), ({"solimp_width": 0.0}, "solimp_width"),
])
def test_values_mujoco_would_not_honour_are_refused(contact, field):
  with pytest.raises(ValueError, match=f"^{field}:"):
    fields_lib.check_all(contact)
