"""Scenes: one robot plus one maze; batches of N scenes whose mazes differ.

One MuJoCo model is built per ``SceneConfig`` with a fixed number of wall slots and
clutter slots. A maze fills some slots; the rest are parked far below the floor, out
of reach. The per-instance fields that collision needs (``geom_pos``, ``geom_quat``,
``geom_size``, ``geom_rbound``, ``geom_aabb``, ``geom_friction``, ``body_pos``) are
stacked with a leading batch axis and mapped with an ``in_axes`` tree (brax /
mujoco_playground style), so ``vmap`` runs N different mazes in one compiled program.

Only the peg collides with the maze: the peg has contype 1 / conaffinity 0, the walls
contype 0 / conaffinity 1, the clutter (screws) 1 / 1, the arm's capsules 0 / 0.

Contact parameters (``contact.py``): every geom that can collide (the peg, the walls, the
screws, the floor) carries the instance's friction and solref (``contact_fields``), so
MuJoCo's combination rules leave them unchanged for every pair.

The screws (``SceneConfig.n_clutter`` slots): capsules on slide x / slide y / hinge yaw
joints at the floor, colliding with the peg, the walls and each other (contype 1 /
conaffinity 1 against the walls' conaffinity 1). A scene with screw slots carries their body
mass, inertia and floor drag per instance (``SCREW_FIELDS``, ``screw_fields``), so that the
mazes of one batch may have screws of their own mass and floor friction
(``maze.Clutter.mass``, ``friction``); a screw without them is the model's (``SCREW_MASS``,
``SCREW_FRICTIONLOSS``). A screw's drag over the floor is dry friction mu m g per slide joint:
0.02 N for a 5 g screw at mu 0.4, so a light screw resists the peg mainly by wedging between
the peg and a wall, not by its drag.

The floor (``SceneConfig.floor``, the world field ``floor_gap`` of ``fields.TABLE``): the
maze's base plate as a plane at ``floor_z`` with contype ``FLOOR_BIT`` / conaffinity 0 and
the peg's conaffinity ``FLOOR_BIT``, so it collides with the peg only (the screws' drag
over the floor is their joint friction). Without it the model is the one of before the
floor existed, the peg held ``PEG_CLEARANCE`` above a floor that is not there.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from typing import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_explorer.world import maze as maze_lib  # noqa: F401 (Geometry)
from mjx_explorer import compat
from mjx_explorer import pytree
from mjx_explorer.world import contact
from mjx_explorer.world import fields as fields_lib
from mjx_explorer.world import robot as robot_lib
from mjx_explorer.world import window as window_lib

PARK_Z = window_lib.PARK_Z
"""Height of unused wall and clutter slots, m: far out of the peg's reach."""

PEG_CLEARANCE = fields_lib.FLOOR_GAP
"""Gap between the peg's bottom and the maze floor at the z set-point, m: the nominal
``floor_gap`` (the peg is held, it does not slide on the floor)."""

FLOOR_BIT = 2
"""Collision bit of the floor: its contype and the peg's conaffinity (walls and screws lack it)."""

CONES = ("pyramidal", "elliptic")
"""MuJoCo's friction cones (``<option cone=...>``; ``SceneConfig.cone``)."""

ELLIPTIC_HESSIAN = compat.install_elliptic_hessian()
"""Whether MJX's elliptic-cone Newton Hessian is summed per contact (``compat``: the same
matrix at linear cost in the contact slots; ``MJX_EXPLORER_STOCK_ELLIPTIC=1`` keeps MJX's)."""


@dataclasses.dataclass(frozen=True)
class SceneConfig:
  """Static (shape-defining) scene options; one compiled program per config.

  Attributes:
    robot: ``"panda"`` (the 7-DOF arm) or ``"peg"`` (the floating peg).
    n_walls: walls a maze of the batch may have (each a model slot, unless ``window``).
    n_clutter: clutter slots (screws: bodies on planar joints the peg can push).
    wall_geom: ``"capsule"`` or ``"box"``: how a wall slab is drawn for collision.
      Capsule walls collide faster with the capsule peg in MJX (docs/BENCHMARKS.md);
      the peg's axis always spans the capsule's height, so it cannot slip over one.
    solver_iterations: MuJoCo solver iterations (4: docs/FACTS.md).
    timestep: s; 0.001 is the robot's 1 kHz control loop.
    window: 0 (full scene: a model slot per wall), or K > 0: the model has K wall slots,
      filled every ``window_every`` control steps with the K walls nearest the peg
      (``world.window``; the maze's walls are ``World.walls``).
    window_every: refresh period of the window, control steps.
    floor: whether the model has the floor geom (the maze's base plate, colliding with the
      peg): True where an instance sets ``floor_gap`` (``instances.scene_for``).
    peg: the peg's collision shape, ``"capsule"`` (the default) or ``"prism"`` (the paper's
      flat-ended cylinder as a convex mesh; ``robot.PEG_SHAPES``).
    cone: MuJoCo's friction cone, ``"pyramidal"`` (MuJoCo's default, and every result
      before 2026-12-25) or ``"elliptic"`` (``CONES``). The pyramid's friction limit depends
      on the direction of slip relative to the contact's tangent frame (up to a factor of
      sqrt 2), and MJX and MuJoCo C choose different tangent frames for the same contact
      (the peg on the floor: MJX the world's y axis, C the peg's tilt), so under the pyramid
      the two engines part in sliding contact; the elliptic cone is isotropic and they agree
      (docs/FIDELITY.md H15 and M15; tests/test_cone.py).
  """

  robot: str = "panda"
  n_walls: int = 40
  n_clutter: int = 0
  wall_geom: str = "capsule"
  solver_iterations: int = 4
  ls_iterations: int = 4
  timestep: float = 0.001
  window: int = 0
  window_every: int = 20
  floor: bool = False
  peg: str = "capsule"
  cone: str = "pyramidal"

  def __post_init__(self):
    if self.cone not in CONES:
      raise ValueError(f"cone: {self.cone!r}; choose one of {', '.join(CONES)}")
    if self.window < 0 or self.window_every < 1:
      raise ValueError(f"window: needs window >= 0 and window_every >= 1, got "
                       f"{self.window} and {self.window_every}")

  @property
  def n_slots(self) -> int:
    """Wall slots of the model: ``window`` if set, else ``n_walls``."""
    return self.window or self.n_walls

  def window_reach(self) -> float:
    """Distance within which a wall may be touched before the next refresh, m."""
    return window_lib.reach(self.window_every, self.timestep, robot_lib.PEG_RADIUS)


# Screws (clutter): a capsule on slide x / slide y / hinge z joints, dragged over the floor.
SCREW_MASS = 0.01          # kg
SCREW_DAMPING = 2.0        # N s/m: viscous drag of a screw pushed over the floor (assumption)
SCREW_FRICTIONLOSS = 0.05  # N: dry friction of the screw on the floor (assumption)
SCREW_SLIDE_ARMATURE = 1e-3  # kg: numerical stabiliser of the 10 g screw at a 1 ms step
SCREW_YAW_ARMATURE = 1e-5    # kg m^2: the same for its 1e-6 kg m^2 yaw inertia
SCREW_QUAT = "0.7071067811865476 0 0.7071067811865476 0"
"""The screw capsule's axis (its local z) turned onto the body's x: lying flat on the floor.
(Until 2026-12-18 it was ``euler="0 90 0"`` under the scene's ``angle="radian"``: 90 rad, a
screw tilted 26.6 deg out of the floor plane, one end 6.7 mm higher than the other.)"""
SCREW_LEVER = 0.25
"""Yaw drag and friction act at a lever of a quarter of the screw's length (``Clutter.length``)."""
GRAVITY = 9.81
"""m/s^2: the model's gravity, for a screw's floor drag mu m g."""
SCREW_MU = SCREW_FRICTIONLOSS / (SCREW_MASS * GRAVITY)
"""The model screw's floor friction coefficient (0.51): the mu of a screw that gives a mass only."""
SCREW_FIELDS = ("body_mass", "body_inertia", "body_subtreemass", "body_invweight0",
                "dof_frictionloss", "dof_invweight0")
"""The per-instance model fields of a scene with screw slots (``screw_fields``): each screw's
mass, inertia and floor drag, and the constants MuJoCo derives from mass (``mj_setConst``)."""


def mjcf(config: SceneConfig) -> str:
  """The scene's MJCF: robot, parked wall slots and clutter slots."""
  spec = robot_lib.get(config.robot, peg_conaffinity=FLOOR_BIT if config.floor else 0,
                       peg=config.peg)
  walls = []
  for i in range(config.n_slots):
    if config.wall_geom == "capsule":
      walls.append(f'<geom name="wall{i}" type="capsule" size="0.005 0.01" pos="0 0 {PARK_Z}" '
                   f'contype="0" conaffinity="1" rgba="0.3 0.5 0.8 1"/>')
    elif config.wall_geom == "box":
      walls.append(f'<geom name="wall{i}" type="box" size="0.01 0.005 0.02" pos="0 0 {PARK_Z}" '
                   f'contype="0" conaffinity="1" rgba="0.3 0.5 0.8 1"/>')
    else:
      raise ValueError(f"wall_geom: unknown {config.wall_geom!r} (choose capsule or box)")
  clutter = []
  for i in range(config.n_clutter):
    lever = SCREW_LEVER * 0.03  # the model screw is 30 mm long (7.5 mm)
    joints = "".join(
        f'<joint name="screw{i}_{n}" type="{t}" axis="{a}" damping="{damp}" '
        f'frictionloss="{loss}" armature="{arm}"/>'
        for n, t, a, damp, loss, arm in (
            ("x", "slide", "1 0 0", SCREW_DAMPING, SCREW_FRICTIONLOSS, SCREW_SLIDE_ARMATURE),
            ("y", "slide", "0 1 0", SCREW_DAMPING, SCREW_FRICTIONLOSS, SCREW_SLIDE_ARMATURE),
            ("yaw", "hinge", "0 0 1", SCREW_DAMPING * lever**2, SCREW_FRICTIONLOSS * lever,
             SCREW_YAW_ARMATURE)))
    clutter.append(
        f'<body name="screw{i}" pos="0 0 {PARK_Z}">{joints}'
        f'<geom name="screw{i}" type="capsule" size="0.004 0.015" quat="{SCREW_QUAT}" mass="{SCREW_MASS}" '
        f'contype="1" conaffinity="1" rgba="0.6 0.6 0.6 1"/>'
        f'</body>')
  floor = ([f'<geom name="floor" type="plane" size="0 0 1" pos="0 0 {PARK_Z}" '
            f'contype="{FLOOR_BIT}" conaffinity="0" rgba="0.85 0.85 0.8 1"/>']
           if config.floor else [])
  nl = "\n"
  return f"""<mujoco model="mjx_explorer_{config.robot}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{config.timestep}" iterations="{config.solver_iterations}"
          ls_iterations="{config.ls_iterations}" cone="{config.cone}">
    <flag eulerdamp="disable"/>
  </option>
  {robot_lib.DEFAULTS_XML.format(armature=robot_lib.ARMATURE, contact=contact.defaults_xml())}
  {robot_lib.peg_asset_xml(config.peg)}
  <worldbody>
    <light pos="0.5 0 1.5" dir="0 0 -1"/>
    {spec.body_xml}
    {nl.join(walls)}
    {nl.join(clutter)}
    {nl.join(floor)}
  </worldbody>
  <actuator>
    {spec.actuator_xml}
  </actuator>
</mujoco>"""


@functools.lru_cache(maxsize=8)
def model(config: SceneConfig) -> mujoco.MjModel:
  """The MuJoCo C model of a scene config (cached)."""
  return mujoco.MjModel.from_xml_string(mjcf(config))


@dataclasses.dataclass(frozen=True)
class Ids:
  """Static indices into the scene model (hashable; safe as a jit static argument)."""

  n_dof: int
  wall_geoms: tuple[int, ...]
  screw_bodies: tuple[int, ...]
  screw_geoms: tuple[int, ...]
  peg_geom: int
  peg_body: int
  tcp_site: int
  floor_geom: int = -1   # -1: the scene has no floor

  @property
  def contact_geoms(self) -> tuple[int, ...]:
    """Every geom that can collide: the peg, the wall slots, the screws, the floor."""
    floor = (self.floor_geom,) if self.floor_geom >= 0 else ()
    return (self.peg_geom, *self.wall_geoms, *self.screw_geoms, *floor)


@functools.lru_cache(maxsize=8)
def ids(config: SceneConfig) -> Ids:
  mc = model(config)
  g = lambda n: mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_GEOM, n)
  b = lambda n: mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_BODY, n)
  return Ids(
      n_dof=robot_lib.get(config.robot).n_dof,
      wall_geoms=tuple(g(f"wall{i}") for i in range(config.n_slots)),
      screw_bodies=tuple(b(f"screw{i}") for i in range(config.n_clutter)),
      screw_geoms=tuple(g(f"screw{i}") for i in range(config.n_clutter)),
      peg_geom=g("peg"), peg_body=b("peg"),
      tcp_site=mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_SITE, "tcp"),
      floor_geom=g("floor") if config.floor else -1)


@pytree.dataclass
class World:
  """Per-instance world: the batched model fields and what the task needs to know.

  Model fields (leading axis = geoms / bodies of the whole model):
    geom_pos, geom_quat, geom_size, geom_rbound, geom_aabb, body_pos; the contact fields
    geom_friction (sliding, torsional, rolling), geom_solref (time constant s, damping
    ratio) and geom_solimp (dmin, dmax, width m, midpoint, power), equal on every colliding
    geom (``Ids.contact_geoms``).
  Task fields:
    qpos0: (nq,) initial joint positions (arm IK solution or peg position, screws at 0).
    ctrl0: (nu,) initial command (gravity compensation at qpos0), N m.
    q_null: (n_dof,) null-space posture target, rad (the initial posture).
    x0: (3,) initial tool centre point, m. heading: (2,) unit initial direction of travel.
    exit, exit_dir: (2,) exit point and direction; exit_halfwidth: scalar, m.
    length: optimal exploration distance of the maze (centre line), m.
    rot_des: (3, 3) desired peg orientation (vertical), world frame.
    z_des: scalar, the z set-point of the tool centre point, m (``floor_gap`` above the
      floor for the peg's bottom; x0's z unless the peg is pressed onto the floor).
    walls: the maze's walls (``window.Walls``) when the scene has a window, else None.
  Screw fields (``SCREW_FIELDS``; None in a scene without screw slots, whose model and
  program stay those of before they existed): body_mass, body_inertia, body_subtreemass,
  body_invweight0, dof_frictionloss, dof_invweight0 of the whole model (``screw_fields``).
  """

  geom_pos: jax.Array
  geom_quat: jax.Array
  geom_size: jax.Array
  geom_rbound: jax.Array
  geom_aabb: jax.Array
  geom_friction: jax.Array
  geom_solref: jax.Array
  geom_solimp: jax.Array
  body_pos: jax.Array
  qpos0: jax.Array
  ctrl0: jax.Array
  q_null: jax.Array
  x0: jax.Array
  heading: jax.Array
  exit: jax.Array
  exit_dir: jax.Array
  exit_halfwidth: jax.Array
  length: jax.Array
  rot_des: jax.Array
  z_des: jax.Array
  walls: window_lib.Walls | None = None
  body_mass: jax.Array | None = None
  body_inertia: jax.Array | None = None
  body_subtreemass: jax.Array | None = None
  body_invweight0: jax.Array | None = None
  dof_frictionloss: jax.Array | None = None
  dof_invweight0: jax.Array | None = None


MODEL_FIELDS = ("geom_pos", "geom_quat", "geom_size", "geom_rbound", "geom_aabb",
                "geom_friction", "geom_solref", "geom_solimp", "body_pos")


def wall_fields(config: SceneConfig, geometry: maze_lib.Geometry) -> dict[str, np.ndarray]:
  """Pose, size, bounding radius and local AABB of each of the ``n_walls`` slots for one maze."""
  return window_lib.wall_fields(config.n_walls, config.wall_geom, geometry)


def tcp_height(geometry: maze_lib.Geometry, floor_gap: float | None = None) -> float:
  """z of the tool centre point (peg centre) with the peg's bottom ``floor_gap`` above the
  floor, m (None: ``PEG_CLEARANCE``)."""
  gap = PEG_CLEARANCE if floor_gap is None else floor_gap
  return geometry.floor_z + gap + robot_lib.PEG_RADIUS + robot_lib.PEG_HALF_LENGTH


def start_pose(geometry: maze_lib.Geometry, lateral: float = 0.0,
               heading_deg: float = 0.0, floor_gap: float | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
  """Start tool centre point (3,) and heading (2,): entry shifted sideways, heading turned.

  The peg starts ``floor_gap`` above the floor, or on it (gap 0) where ``floor_gap < 0``:
  it is pressed down by the impedance from there, never started inside the floor."""
  e = np.asarray(geometry.entry_dir, float)
  normal = np.array([-e[1], e[0]])
  xy = np.asarray(geometry.entry, float) + lateral * normal
  c, s = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
  heading = np.array([c * e[0] - s * e[1], s * e[0] + c * e[1]])
  start_gap = None if floor_gap is None else max(floor_gap, 0.0)
  return np.array([xy[0], xy[1], tcp_height(geometry, start_gap)]), heading


ROT_DOWN = np.diag([1.0, -1.0, -1.0])
"""Peg pointing down (flange z = -z of the base), the Panda's flange orientation at q = 0."""


def solve_ik(config: SceneConfig, x_target: np.ndarray, rot_target: np.ndarray = ROT_DOWN,
             q_seed: Sequence[float] = robot_lib.Q_READY, iters: int = 200,
             tol: float = 1e-6) -> np.ndarray:
  """Damped least-squares IK (MuJoCo C) for the tool centre point and orientation.

  Starts from ``q_seed``; where that ends in a local minimum (a target far to the side of the
  base, where the seed's first joint points away), it starts once more from the seed with the
  first joint turned towards the target (``atan2(y, x)``). A target reached from ``q_seed``
  gives the same joints as before this second start existed.

  Raises:
    ValueError: the pose is not reached within the joint limits from either start.
  """
  mc = model(config)
  idx = ids(config)
  dc = mujoco.MjData(mc)
  lo, hi = mc.jnt_range[:7, 0], mc.jnt_range[:7, 1]
  jacp, jacr = np.zeros((3, mc.nv)), np.zeros((3, mc.nv))
  turned = np.array(q_seed, float)
  turned[0] = np.clip(math.atan2(x_target[1], x_target[0]), lo[0] + 1e-3, hi[0] - 1e-3)
  for seed in (np.array(q_seed, float), turned):
    q, err = seed, np.inf
    for _ in range(iters):
      dc.qpos[:7] = q
      mujoco.mj_kinematics(mc, dc)
      mujoco.mj_comPos(mc, dc)
      x = dc.site_xpos[idx.tcp_site]
      rot = dc.site_xmat[idx.tcp_site].reshape(3, 3)
      e_rot = 0.5 * sum(np.cross(rot[:, i], rot_target[:, i]) for i in range(3))
      e = np.concatenate([x_target - x, e_rot])
      err = np.linalg.norm(e)
      if err < tol:
        break
      mujoco.mj_jacSite(mc, dc, jacp, jacr, idx.tcp_site)
      jac = np.concatenate([jacp[:, :7], jacr[:, :7]])
      dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), e)
      q = np.clip(q + dq, lo + 1e-3, hi - 1e-3)
    if err <= 1e-4:
      return q
  raise ValueError(f"start pose: IK did not reach {np.round(x_target, 3).tolist()} "
                   f"(residual {err:.2e}): outside the Panda's reach with the peg vertical")


def contact_fields(config: SceneConfig, **contact_values: float | None) -> dict[str, np.ndarray]:
  """``geom_friction``, ``geom_solref`` and ``geom_solimp`` with one instance's contact values.

  ``contact_values``: the contact fields of ``fields.TABLE`` (``fields.CONTACT_KEYS``).

  Every colliding geom gets the same values, so MuJoCo's combination rules (max friction,
  solmix-weighted solref) leave them unchanged for every pair. ``None``: the nominal value.

  Raises:
    ValueError: a value outside the field's physical range (``fields.check_value``).
  """
  fields_lib.check_all(contact_values, timestep=config.timestep)
  v = fields_lib.contact_values(**contact_values)
  mc = model(config)
  c = list(ids(config).contact_geoms)
  geom_friction, geom_solref = mc.geom_friction.copy(), mc.geom_solref.copy()
  geom_solimp = mc.geom_solimp.copy()
  geom_friction[c, 0] = v["friction"]
  geom_solref[c] = [v["solref_timeconst"], v["solref_dampratio"]]
  geom_solimp[c] = contact.solimp(v["solimp_dmin"], v["solimp_width"])
  return {"geom_friction": geom_friction, "geom_solref": geom_solref, "geom_solimp": geom_solimp}


@functools.lru_cache(maxsize=512)
def capsule_inertia(radius: float, half: float, mass: float
                    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
  """(principal inertia (kg m^2), principal frame quaternion) of a solid capsule of
  ``radius`` and ``half`` length (m) and ``mass`` (kg) lying along x, as MuJoCo infers them
  from the screw geom (a one-geom model)."""
  mc = mujoco.MjModel.from_xml_string(
      f'<mujoco><worldbody><body><freejoint/><geom type="capsule" size="{radius!r} {half!r}" '
      f'quat="{SCREW_QUAT}" mass="{mass!r}"/></body></worldbody></mujoco>')
  return tuple(mc.body_inertia[1].tolist()), tuple(mc.body_iquat[1].tolist())


def _in_frame(inertia: Sequence[float], iquat: Sequence[float], frame: np.ndarray) -> np.ndarray:
  """Principal ``inertia`` of frame ``iquat`` expressed in the principal frame ``frame``
  (the same axes up to order; diagonal). Equal frames: the values themselves, bit for bit."""
  if np.array_equal(np.asarray(iquat), frame):
    return np.asarray(inertia, float)
  rot = lambda q: (lambda r: (mujoco.mju_quat2Mat(r, np.asarray(q, float)), r.reshape(3, 3))[1])(
      np.zeros(9))
  full = rot(iquat) @ np.diag(inertia) @ rot(iquat).T
  return (rot(frame).T @ full @ rot(frame)).diagonal()


def screw_fields(config: SceneConfig, geometry: maze_lib.Geometry) -> dict[str, np.ndarray]:
  """The per-instance screw fields (``SCREW_FIELDS``) of one maze's clutter.

  Every screw of the maze has the inertia of its own capsule (radius, length) at its mass
  (``capsule_inertia``), as MuJoCo C infers it when the screw is compiled in (``c_spec``).
  A screw whose maze item gives ``mass`` m or ``friction`` mu (``maze.Clutter``) gets the mass
  m (else ``SCREW_MASS``) and the floor drag mu m g (N; mu else ``SCREW_MU``) on each slide
  joint and mu m g ``SCREW_LEVER`` length (N m) on its yaw hinge: the Coulomb friction of a
  screw lying on the floor, as joint frictionloss. Screws without them keep the model's mass
  and drag, unused slots everything of the model. The constants MuJoCo derives from the
  masses (body_subtreemass, body_invweight0, dof_invweight0) are recomputed by
  ``mj_setConst``; where nothing differs from the model, its own arrays are returned.
  """
  mc = model(config)
  idx = ids(config)
  body = np.asarray(getattr(geometry, "clutter_body", np.zeros((0, 2))), float).reshape(-1, 2)
  rows = np.asarray(geometry.clutter, float).reshape(-1, 6)
  body = np.concatenate([body, np.full((len(rows) - len(body), 2), np.nan)])
  m2 = copy.copy(mc)
  for i, b in enumerate(idx.screw_bodies[:len(rows)]):
    given_m, given_mu = body[i]
    own = math.isfinite(given_m) or math.isfinite(given_mu)
    mass = float(given_m) if math.isfinite(given_m) else SCREW_MASS
    _, _, radius, half, _, _ = rows[i]
    # in the principal frame of the scene's screw body (from the model capsule)
    m2.body_inertia[b] = _in_frame(*capsule_inertia(float(radius), float(half), mass),
                                   mc.body_iquat[b])
    if own:
      m2.body_mass[b] = mass
      drag = (float(given_mu) if math.isfinite(given_mu) else SCREW_MU) * mass * GRAVITY
      dof = mc.body_dofadr[b]
      m2.dof_frictionloss[dof:dof + 3] = [drag, drag, drag * SCREW_LEVER * 2 * half]
  if all(np.array_equal(getattr(m2, f), getattr(mc, f)) for f in SCREW_FIELDS):
    return {f: getattr(mc, f).copy() for f in SCREW_FIELDS}
  mujoco.mj_setConst(m2, mujoco.MjData(m2))
  return {f: getattr(m2, f).copy() for f in SCREW_FIELDS}


def make_world(config: SceneConfig, geometry: maze_lib.Geometry, lateral: float = 0.0,
               heading_deg: float = 0.0, floor_gap: float | None = None,
               **contact_values: float | None) -> World:
  """The per-instance world (numpy leaves) of one maze, one start perturbation and contact.

  ``contact_values`` (``fields.CONTACT_KEYS``: friction, solref_timeconst s,
  solref_dampratio, solimp_dmin, solimp_width m) set the contact of every colliding pair
  (``contact_fields``); ``None`` or absent means the nominal value. ``floor_gap`` (m): the
  peg's bottom above the floor at the z set-point (``z_des``); it needs a scene with a floor
  (``SceneConfig.floor``), whose plane it puts at the maze's ``floor_z``.

  A planar maze only: a 3-D maze's geometry (``maze3d.Geometry3``) gets its world from
  ``scene3d.make_world``; ``worlds.make_world`` picks between the two.

  Raises:
    ValueError: a value outside its field's range, ``floor_gap`` in a scene without floor,
      or a 3-D maze's geometry.
  """
  if getattr(geometry, "dim", 2) == 3:
    raise ValueError("a 3-D maze's world comes from scene3d.make_world (worlds.make_world)")
  mc = model(config)
  idx = ids(config)
  if floor_gap is not None:
    fields_lib.check_value("floor_gap", floor_gap, config.timestep)
    if not config.floor:
      raise ValueError("floor_gap: the scene has no floor (SceneConfig(floor=True))")
  x0, heading = start_pose(geometry, lateral, heading_deg, floor_gap)
  z_des = tcp_height(geometry, floor_gap)
  maze_walls = (window_lib.walls_of(geometry, config.n_walls, config.wall_geom)
                if config.window else None)
  if maze_walls is None:
    walls = wall_fields(config, geometry)
  else:  # the window's first fill, around the start
    first, _, _ = window_lib.nearest(maze_walls, x0[:2], config.window, config.window_reach())
    walls = window_lib.gather(maze_walls, np.asarray(first))
  fields = contact_fields(config, **contact_values)
  geom_pos, geom_quat = mc.geom_pos.copy(), mc.geom_quat.copy()
  geom_size, geom_rbound = mc.geom_size.copy(), mc.geom_rbound.copy()
  geom_aabb = mc.geom_aabb.copy()
  body_pos = mc.body_pos.copy()
  if idx.floor_geom >= 0:
    geom_pos[idx.floor_geom] = [0.0, 0.0, geometry.floor_z]
  w = list(idx.wall_geoms)
  geom_pos[w], geom_quat[w], geom_size[w] = walls["pos"], walls["quat"], walls["size"]
  geom_rbound[w], geom_aabb[w] = walls["rbound"], walls["aabb"]
  clutter = np.asarray(geometry.clutter, float).reshape(-1, 6)
  if len(clutter) > config.n_clutter:
    raise ValueError(f"n_clutter: maze has {len(clutter)} clutter items, scene has "
                     f"{config.n_clutter} slots")
  for i, body in enumerate(idx.screw_bodies):
    if i < len(clutter):
      x, y, radius, half, yaw, _ = clutter[i]
      body_pos[body] = [x, y, geometry.floor_z + radius]
      g = idx.screw_geoms[i]
      geom_size[g, :2] = [radius, half]
      geom_rbound[g] = radius + half
      geom_aabb[g, 3:] = [radius, radius, half + radius]
      c, s = math.cos(yaw / 2), math.sin(yaw / 2)
      geom_quat[g] = window_lib.quat_mul(np.array([c, 0, 0, s]), mc.geom_quat[g])
  screws = screw_fields(config, geometry) if config.n_clutter else {}
  return World(
      geom_pos=geom_pos, geom_quat=geom_quat, geom_size=geom_size, geom_rbound=geom_rbound,
      geom_aabb=geom_aabb, **fields, **screws, body_pos=body_pos,
      **start_state(config, mc, x0),
      x0=x0, heading=heading, exit=np.asarray(geometry.exit, float),
      exit_dir=np.asarray(geometry.exit_dir, float),
      exit_halfwidth=np.asarray(geometry.exit_halfwidth, float),
      length=np.asarray(geometry.length, float), z_des=np.asarray(z_des, float),
      walls=maze_walls)


def start_state(config: SceneConfig, mc: mujoco.MjModel, x0: np.ndarray) -> dict[str, np.ndarray]:
  """The robot at rest with its tool centre point at ``x0`` (3,), m, as ``World`` fields.

  The Panda's joints from the IK (``solve_ik``: the peg vertical, the null-space target
  ``q_null`` its solution), the floating peg's slide joints at ``x0`` (``q_null`` unused,
  zeros); then forward kinematics: ``ctrl0`` the gravity torques ``qfrc_bias`` clipped to
  the robot's torque limits (the first command) and ``rot_des`` the tool's rotation there
  (the orientation set-point of Eq. 1). Planar and 3-D worlds (``scene3d``) share it.
  """
  dc = mujoco.MjData(mc)
  spec = robot_lib.get(config.robot)
  if spec.kind == "panda":
    q = solve_ik(config, x0)
    dc.qpos[:7] = q
    q_null = q
  else:
    dc.qpos[:3] = x0
    q_null = np.zeros(3)
  mujoco.mj_forward(mc, dc)
  ctrl0 = np.clip(dc.qfrc_bias[:spec.n_dof], -np.array(spec.tau_max), np.array(spec.tau_max))
  return {"qpos0": dc.qpos.copy(), "ctrl0": ctrl0, "q_null": np.asarray(q_null, float),
          "rot_des": dc.site_xmat[ids(config).tcp_site].reshape(3, 3).copy()}


def c_model(config: SceneConfig, world: World) -> mujoco.MjModel:
  """A MuJoCo C model compiled with one instance's maze in place (for C oracles, rendering).

  Editing ``geom_pos`` of a compiled C model is not enough: MuJoCo C builds the bounding
  volume hierarchy of static world geoms at compile time, so the maze is compiled in.
  """
  return c_spec(config, world).compile()


def c_spec(config: SceneConfig, world: World) -> mujoco.MjSpec:
  """The ``MjSpec`` that ``c_model`` compiles (one instance's maze in place), to extend
  before compiling (``loop.backend_c`` adds a contact sensor)."""
  spec = mujoco.MjSpec.from_string(mjcf(config))
  idx = ids(config)
  names = [f"wall{i}" for i in range(config.n_slots)] + [f"screw{i}" for i in range(config.n_clutter)]
  gids = list(idx.wall_geoms) + list(idx.screw_geoms)
  for name, g in zip(names, gids):
    geom = spec.geom(name)
    geom.quat = np.asarray(world.geom_quat[g], float)
    geom.size = np.asarray(world.geom_size[g], float)
    if name.startswith("wall"):
      geom.pos = np.asarray(world.geom_pos[g], float)
  mc = model(config)
  for i, b in enumerate(idx.screw_bodies):
    spec.body(f"screw{i}").pos = np.asarray(world.body_pos[b], float)
    if world.body_mass is not None and (
        world.body_mass[b] != mc.body_mass[b]
        or np.any(np.asarray(world.dof_frictionloss)[mc.body_dofadr[b]:mc.body_dofadr[b] + 3]
                  != mc.dof_frictionloss[mc.body_dofadr[b]:mc.body_dofadr[b] + 3])):
      # the maze's own screw: its mass on the geom (the compiler infers the capsule's
      # inertia, as screw_fields does) and its floor drag on the joints
      spec.geom(f"screw{i}").mass = float(world.body_mass[b])
      for k, n in enumerate(("x", "y", "yaw")):
        spec.joint(f"screw{i}_{n}").frictionloss = float(
            world.dof_frictionloss[mc.body_dofadr[b] + k])
  if idx.floor_geom >= 0:
    spec.geom("floor").pos = np.asarray(world.geom_pos[idx.floor_geom], float)
    names, gids = names + ["floor"], gids + [idx.floor_geom]
  for name, g in zip(["peg"] + names, [idx.peg_geom] + gids):
    geom = spec.geom(name)
    geom.friction = np.asarray(world.geom_friction[g], float)
    geom.solref = np.asarray(world.geom_solref[g], float)
    geom.solimp = np.asarray(world.geom_solimp[g], float)
  return spec


def stack(worlds: Sequence[World]) -> World:
  """A batch of worlds: every leaf gains a leading axis (float32 jax arrays)."""
  return jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs), jnp.float32), *worlds)


def put_model(config: SceneConfig) -> mjx.Model:
  """The MJX model of a scene config."""
  return mjx.put_model(model(config))


def _fields_of(world: World | None) -> tuple[str, ...]:
  """The model fields a world sets: ``MODEL_FIELDS``, and ``SCREW_FIELDS`` where it has them."""
  screws = world is not None and world.body_mass is not None
  return MODEL_FIELDS + (SCREW_FIELDS if screws else ())


def with_world(m: mjx.Model, world: World) -> mjx.Model:
  """The MJX model with one instance's (or, mapped, each instance's) maze fields."""
  return m.replace(**{f: getattr(world, f) for f in _fields_of(world)})


def model_in_axes(m: mjx.Model, world: World | None = None) -> mjx.Model:
  """``in_axes`` tree of a batched model: axis 0 on the per-instance fields, else None
  (the screw fields too where ``world`` has them)."""
  axes = jax.tree_util.tree_map(lambda _: None, m)
  return axes.replace(**{f: 0 for f in _fields_of(world)})


def batched_model(m: mjx.Model, worlds: World) -> tuple[mjx.Model, mjx.Model]:
  """(batched model, in_axes): the model with stacked per-instance fields, brax style."""
  return with_world(m, worlds), model_in_axes(m, worlds)


def init_data(m: mjx.Model, world: World) -> mjx.Data:
  """MJX data at the instance's initial state (single instance; vmap for a batch)."""
  d = mjx.make_data(m)
  return d.replace(qpos=world.qpos0.astype(d.qpos.dtype),
                   ctrl=d.ctrl.at[:world.ctrl0.shape[0]].set(world.ctrl0))
