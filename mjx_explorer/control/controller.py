"""Cartesian impedance controller on a torque-controlled arm (Eq. 1-3).

``tau = J^T F_c + tau_st + c(q, qd) + g(q)``: the Cartesian force of Eq. 3 through the
Jacobian transpose (Eq. 2), a null-space posture torque ``tau_st`` and the robot's own
gravity and Coriolis compensation (the Franka torque interface provides g(q); the
controller adds the Coriolis term, as libfranka's examples do). Commands obey the
published torque and torque-rate limits. The floating peg runs the same law with
J = I (3 x 3) and no orientation part.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_explorer.control import kinematics
from mjx_explorer.world import robot as robot_lib


def orientation_error(rot: jax.Array, rot_des: jax.Array) -> jax.Array:
  """Rotation-vector-like error from ``rot`` to ``rot_des``: 1/2 sum_i r_i x r_des,i (rad)."""
  return 0.5 * jnp.sum(jnp.cross(rot.T, rot_des.T), axis=0)


def rotational_moment(tcp: kinematics.TcpState, rot_des: jax.Array, k_rot,
                      zeta_rot) -> jax.Array:
  """Orientation part of Eq. 3: M = k_rot e_R - 2 zeta sqrt(k_rot) omega (desired omega 0), N m."""
  return k_rot * orientation_error(tcp.rot, rot_des) - 2.0 * zeta_rot * jnp.sqrt(k_rot) * tcp.omega


def null_space_torque(tcp: kinematics.TcpState, q: jax.Array, qd: jax.Array,
                      q_null: jax.Array, k_null) -> jax.Array:
  """tau_st of Eq. 2: posture torque projected into the null space of J (n,).

  N = I - J^T J#^T with the damped pseudo-inverse J# = J^T (J J^T + lambda^2 I)^-1, on the
  step's damped Gram matrix ``tcp.gram`` (shared with the force estimate).
  """
  jac = tcp.jac
  jac_pinv = jac.T @ kinematics.solve_gram(tcp, jnp.eye(jac.shape[0]))
  proj = jnp.eye(jac.shape[1]) - jac.T @ jac_pinv.T
  return proj @ (k_null * (q_null - q) - 2.0 * jnp.sqrt(k_null) * qd)


def joint_torque(spec: robot_lib.RobotSpec, tcp: kinematics.TcpState, f_c: jax.Array,
                 moment: jax.Array, posture: jax.Array | None, bias: jax.Array) -> jax.Array:
  """Eq. 2 with compensation: tau = J^T [F_c; M] + tau_st + qfrc_bias (N m or N).

  ``posture``: tau_st (``null_space_torque``) on the arm; None on the peg (no orientation).
  """
  if spec.has_rotation:
    tau = tcp.jac.T @ jnp.concatenate([f_c, moment])
    tau = tau + posture
  else:
    tau = tcp.jac.T @ f_c
  return tau + bias


def limit_torque(spec: robot_lib.RobotSpec, tau: jax.Array, tau_prev: jax.Array,
                 dt: float) -> jax.Array:
  """Clamps to the torque-rate limit (|dtau| <= 1000 N m/s * dt) and the torque limit."""
  tau_max = jnp.asarray(spec.tau_max)
  if spec.tau_rate_max < float("inf"):
    step = spec.tau_rate_max * dt
    tau = tau_prev + jnp.clip(tau - tau_prev, -step, step)
  return jnp.clip(tau, -tau_max, tau_max)


def joint_friction(spec: robot_lib.RobotSpec, qd: jax.Array, scale) -> jax.Array:
  """Friction torque opposing the joints' motion (n,), N m (N on the peg), to apply.

  -scale tau_f(qd), tau_f = p1 / (1 + exp(-p2 (qd + p3))) - p1 / (1 + exp(-p2 p3)): the
  model of Gaz et al. 2019 (docs/FACTS.md; ``RobotSpec.friction``), zero at rest. The
  Franka's link-side torque sensors do not see it, so it acts on the motion only (the
  force estimate reads ``qfrc_constraint``).
  """
  p1, p2, p3 = (jnp.asarray(p) for p in spec.friction)
  tau_f = p1 * jax.nn.sigmoid(p2 * (qd + p3)) - p1 * jax.nn.sigmoid(p2 * p3)
  return -scale * tau_f
