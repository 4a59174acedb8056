"""Robot models: the Franka Emika Panda (own MJCF from published numbers) and a floating peg.

The Panda is written from the modified-DH table of the Franka documentation, the link
inertials of Gaz et al. (RA-L 2019) and the joint and torque limits of the Franka
documentation (all in docs/FACTS.md). Links carry primitive capsules (the
self-collision capsules of franka_ros) for drawing only; only the peg collides with
the maze. Actuators are ``motor``s: the controller commands joint torques, as on the
real robot's torque interface, clamped to the published torque limits.

The floating peg is the cheap second robot: the same capsule peg on three Cartesian
slide joints, driven by the same Cartesian force law (its Jacobian is the identity).
Both return a ``RobotSpec`` so that the controller, the sensing and the rollout are
written once.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

# Modified DH (Craig): (a, d, alpha) of joints 1..7 and the flange (docs/FACTS.md).
DH = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
)
FLANGE_D = 0.107

Q_MIN = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
Q_MAX = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
QD_MAX = (2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100)
TAU_MAX = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
TAU_RATE_MAX = 1000.0  # N m / s on every joint

# Gaz et al. 2019: mass kg, CoM m (DH link frame), inertia Ixx Iyy Izz Ixy Ixz Iyz kg m^2.
INERTIALS = (
    (4.970684, (0.003875, 0.002081, -0.04762),
     (0.70337, 0.70661, 0.009117, -0.000139, 0.006772, 0.019169)),
    (0.646926, (-0.003141, -0.02872, 0.003495),
     (0.007962, 0.02811, 0.025995, -0.003925, 0.010254, 0.000704)),
    (3.228604, (0.027518, 0.039252, -0.066502),
     (0.037242, 0.036155, 0.01083, -0.004761, -0.011396, -0.012805)),
    (3.587895, (-0.05317, 0.104419, 0.027454),
     (0.025853, 0.019552, 0.028323, 0.007796, -0.001332, 0.008641)),
    (1.225946, (-0.011953, 0.041065, -0.038437),
     (0.035549, 0.029474, 0.008627, -0.002117, -0.004037, 0.000229)),
    (1.666555, (0.060149, -0.014117, -0.010517),
     (0.001964, 0.004354, 0.005433, 0.000109, -0.001158, 0.000341)),
    (0.735522, (0.010517, -0.004252, 0.061597),
     (0.012516, 0.010027, 0.004815, -0.000428, -0.001196, -0.000741)),
)

# franka_ros self-collision capsules: (radius, length, centre) per link, axis z.
LINK_CAPSULES = (
    ((0.06, 0.283, (0, 0, -0.1915)),),
    ((0.06, 0.12, (0, 0, 0)),),
    ((0.06, 0.15, (0, 0, -0.145)),),
    ((0.06, 0.12, (0, 0, 0)),),
    ((0.06, 0.10, (0, 0, -0.26)), (0.025, 0.14, (0, 0.08, -0.13))),
    ((0.05, 0.08, (0, 0, -0.03)),),
    ((0.04, 0.14, (0, 0, 0.01)),),
)

PEG_RADIUS = 0.015       # m: the paper's peg, 30 mm diameter
PEG_HALF_LENGTH = 0.0125  # m: half the cylinder part; 2 (r + l) = 55 mm overall
PEG_MASS = 0.05           # kg: PLA, 30 x 55 mm

ARMATURE = 0.1
"""Reflected rotor inertia per joint, kg m^2. Not in Gaz et al. (who identify link-side
parameters); MuJoCo Menagerie's Panda uses the same value. It keeps the explicit 1 ms
integration of the torque-controlled wrist stable; see docs/REPRODUCTION.md."""

Q_READY = (0.0, -0.2, 0.0, -2.2, 0.0, 2.0, math.pi / 4)
"""IK seed: elbow up, flange pointing down."""

FLOATING_PEG_MASS = 2.0  # kg: the floating peg's (apparent) mass, as in docs/FACTS.md

GAZ_FRICTION = (
    (0.546, 0.872, 0.641, 1.279, 0.839, 0.303, 0.565),
    (5.12, 9.07, 10.14, 5.59, 8.35, 17.13, 10.34),
    (0.0395, 0.0259, -0.0461, 0.0362, 0.0262, -0.0210, 0.0036))
"""(p1 N m, p2 s/rad, p3 rad/s) per joint of the Panda's friction model (Gaz et al. 2019,
docs/FACTS.md): tau_f = p1 / (1 + exp(-p2 (qd + p3))) - p1 / (1 + exp(-p2 p3))."""

PEG_FRICTION = ((3.0,) * 3, (20.0,) * 3, (0.0,) * 3)
"""The floating peg's equivalent of ``GAZ_FRICTION`` per slide axis (p1 N, p2 s/m, p3 m/s).

An assumption, of the Panda's order at the peg: Gaz's p1 / 2 = 0.15-0.64 N m per joint at a
lever of 0.4-0.7 m from the joint axes is 0.3-1.5 N, so a Coulomb level p1 / 2 = 1.5 N per
axis; Gaz's p2 of 5-17 s/rad over the same lever is about 20 s/m. With p3 = 0 the model is
(p1 / 2) tanh(p2 v / 2): 1.5 N at full slip, 0.57 N at v_constE = 0.04 m/s."""


@dataclasses.dataclass(frozen=True)
class RobotSpec:
  """Static description of a robot that the controller needs (hashable, not traced).

  Attributes:
    kind: ``"panda"`` or ``"peg"``.
    xml: the robot's MJCF body tree (a ``<worldbody>`` fragment), actuators and options.
    n_dof: actuated degrees of freedom (the first ``n_dof`` of qpos/qvel).
    has_rotation: whether the controller also holds the orientation (6-DOF law).
    tau_max: torque (force) limit per actuator, N m (N).
    tau_rate_max: torque rate limit, N m / s (inf for the peg).
    friction: (p1, p2, p3) per joint of the joint friction model (``GAZ_FRICTION``), scaled
      per instance by ``Params.joint_friction``.
  """

  kind: str
  body_xml: str
  actuator_xml: str
  n_dof: int
  has_rotation: bool
  tau_max: tuple[float, ...]
  tau_rate_max: float
  friction: tuple[tuple[float, ...], ...] = ((), (), ())


def _f(v) -> str:
  return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def dh_frame(a: float, d: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
  """Modified-DH body offset: pos = (a, -d sin alpha, d cos alpha), quat = rot_x(alpha)."""
  pos = np.array([a, -d * math.sin(alpha), d * math.cos(alpha)])
  quat = np.array([math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0])
  return pos, quat


def _panda_body_xml(peg_conaffinity: int = 0, peg: str = "capsule") -> str:
  close = []
  lines = ['<body name="link0" childclass="panda">',
           '  <geom type="capsule" size="0.06" fromto="0 0 0.03 0 0 0.11"/>']
  for i, ((a, d, alpha), (mass, com, inertia)) in enumerate(zip(DH, INERTIALS)):
    pos, quat = dh_frame(a, d, alpha)
    n = i + 1
    lines.append(f'<body name="link{n}" pos="{_f(pos)}" quat="{_f(quat)}">')
    lines.append(f'  <joint name="joint{n}" range="{Q_MIN[i]} {Q_MAX[i]}"/>')
    lines.append(f'  <inertial pos="{_f(com)}" mass="{mass}" fullinertia="{_f(inertia)}"/>')
    for radius, length, centre in LINK_CAPSULES[i]:
      c = np.array(centre, float)
      p0, p1 = c - [0, 0, length / 2], c + [0, 0, length / 2]
      lines.append(f'  <geom type="capsule" size="{radius}" fromto="{_f(p0)} {_f(p1)}"/>')
    close.append("</body>")
  lines.append(f'<body name="flange" pos="0 0 {FLANGE_D}">')
  lines.append(_peg_xml(PEG_MASS, z=PEG_RADIUS + PEG_HALF_LENGTH, conaffinity=peg_conaffinity,
                        shape=peg))
  lines.append("</body>")
  lines.extend(close)
  lines.append("</body>")
  return "\n".join(lines)


PEG_SHAPES = ("capsule", "prism")
"""The peg's collision shape. ``capsule`` (the default): radius ``PEG_RADIUS``, rounded ends,
55 mm overall. ``prism``: the paper's flat-ended 30 x 55 mm cylinder as a convex
``PRISM_SIDES``-gon prism mesh (MJX has no cylinder-box collision, but collides convex meshes
with planes, boxes and capsules), its flats ``PEG_RADIUS`` from the axis. The prism's flat
bottom meets a screw lying on the floor with its side, where the capsule's rounded end rides
over it (docs/FIDELITY.md, H12)."""
PRISM_SIDES = 16


def check_peg_shape(shape: str) -> None:
  """Raises ValueError (one line) unless ``shape`` is one of ``PEG_SHAPES``."""
  if shape not in PEG_SHAPES:
    raise ValueError(f"peg: unknown peg shape {shape!r} (choose {' or '.join(PEG_SHAPES)})")


def prism_vertices(sides: int = PRISM_SIDES) -> np.ndarray:
  """(2 sides, 3) vertices of the prism peg, m: a regular polygon whose flats lie
  ``PEG_RADIUS`` from the axis, at z = +-(PEG_RADIUS + PEG_HALF_LENGTH) (55 mm overall)."""
  ang = (np.arange(sides) + 0.5) * 2 * math.pi / sides
  rim = PEG_RADIUS / math.cos(math.pi / sides)
  h = PEG_RADIUS + PEG_HALF_LENGTH
  ring = np.c_[rim * np.cos(ang), rim * np.sin(ang)]
  return np.concatenate([np.c_[ring, -h * np.ones(sides)], np.c_[ring, h * np.ones(sides)]])


def peg_asset_xml(shape: str = "capsule") -> str:
  """The ``<asset>`` the peg needs: the prism's mesh, or nothing for the capsule."""
  check_peg_shape(shape)
  if shape == "capsule":
    return ""
  return f'<asset><mesh name="peg_prism" vertex="{_f(prism_vertices().ravel())}"/></asset>'


def _peg_xml(mass: float, z: float, conaffinity: int = 0, shape: str = "capsule") -> str:
  """The peg body: a capsule or prism (``PEG_SHAPES``) along its local z, the tool centre
  point at its centre.

  ``conaffinity``: 0, or the floor's bit (``scene.FLOOR_BIT``) in a scene with a floor."""
  geom = (f'type="capsule" size="{PEG_RADIUS} {PEG_HALF_LENGTH}"' if shape == "capsule"
          else 'type="mesh" mesh="peg_prism"')
  return (
      f'<body name="peg" pos="0 0 {z}">\n'
      f'  <inertial pos="0 0 0" mass="{mass}" diaginertia="1e-5 1e-5 1e-5"/>\n'
      f'  <geom name="peg" {geom} '
      f'contype="1" conaffinity="{conaffinity}" condim="3" '
      f'rgba="0.9 0.6 0.1 1" group="0"/>\n'
      f'  <site name="tcp" pos="0 0 0" size="0.004"/>\n'
      f'</body>')


def panda(peg_conaffinity: int = 0, peg: str = "capsule") -> RobotSpec:
  """The Franka Emika Panda with the paper's peg on its flange (7 torque-controlled joints)."""
  actuators = "\n".join(
      f'<motor name="tau{n}" joint="joint{n}" ctrlrange="{-t} {t}" ctrllimited="true"/>'
      for n, t in zip(range(1, 8), TAU_MAX))
  return RobotSpec(
      kind="panda", body_xml=_panda_body_xml(peg_conaffinity, peg), actuator_xml=actuators, n_dof=7,
      has_rotation=True, tau_max=TAU_MAX, tau_rate_max=TAU_RATE_MAX, friction=GAZ_FRICTION)


def floating_peg(f_max: float = 200.0, peg_conaffinity: int = 0, peg: str = "capsule") -> RobotSpec:
  """The peg on three Cartesian slide joints (x, y, z): qpos is the tool centre point."""
  joints = "\n".join(
      f'  <joint name="slide_{ax}" type="slide" axis="{v}" damping="0"/>'
      for ax, v in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")))
  body = (f'<body name="carriage">\n{joints}\n'
          f'{_peg_xml(FLOATING_PEG_MASS, z=0.0, conaffinity=peg_conaffinity, shape=peg)}\n</body>')
  actuators = "\n".join(
      f'<motor name="f{ax}" joint="slide_{ax}" ctrlrange="{-f_max} {f_max}" ctrllimited="true"/>'
      for ax in "xyz")
  return RobotSpec(
      kind="peg", body_xml=body, actuator_xml=actuators, n_dof=3,
      has_rotation=False, tau_max=(f_max,) * 3, tau_rate_max=math.inf, friction=PEG_FRICTION)


def get(kind: str, peg_conaffinity: int = 0, peg: str = "capsule") -> RobotSpec:
  """``"panda"`` or ``"peg"``; ``peg_conaffinity``: the peg geom's (a scene's floor bit);
  ``peg``: its shape (``PEG_SHAPES``)."""
  check_peg_shape(peg)
  if kind == "panda":
    return panda(peg_conaffinity, peg)
  if kind == "peg":
    return floating_peg(peg_conaffinity=peg_conaffinity, peg=peg)
  raise ValueError(f"robot: unknown robot {kind!r} (choose panda or peg)")


DEFAULTS_XML = """
<default>
  <geom {contact}/>
  <default class="panda">
    <joint axis="0 0 1" limited="true" armature="{armature}" damping="0"/>
    <geom contype="0" conaffinity="0" group="1" rgba="0.95 0.95 0.95 1"/>
  </default>
</default>
"""


def dh_forward(q: np.ndarray) -> np.ndarray:
  """Flange pose (4x4, base frame) by the modified-DH product (NumPy oracle for tests)."""
  t = np.eye(4)
  for (a, d, alpha), qi in zip(DH + ((0.0, FLANGE_D, 0.0),), list(q) + [0.0]):
    ca, sa, cq, sq = math.cos(alpha), math.sin(alpha), math.cos(qi), math.sin(qi)
    t = t @ np.array([[cq, -sq, 0, a],
                      [sq * ca, cq * ca, -sa, -d * sa],
                      [sq * sa, cq * sa, ca, d * ca],
                      [0, 0, 0, 1]])
  return t
