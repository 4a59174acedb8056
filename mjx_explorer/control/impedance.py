"""Self-tuning impedance unit (Eq. 9-12) and the Cartesian force law (Eq. 3), translational part.

The stiffness and damping ellipsoids have their major axis along the motion vector
u1 = x_d,t - x_d,t-1 and are isotropic across it. All functions are single-instance and
pure (callers ``vmap``/``jit``); positions in m, stiffness in N/m, damping in N s/m.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from mjx_explorer.safe_math import safe_norm, safe_normalise

_PARALLEL_TOL = 0.1
"""Below this norm the projected previous u2 is treated as parallel to u1 (then prev u3 is used).

For an orthonormal previous basis, |proj(prev_u2)| < 0.1 implies |proj(prev_u3)| > 0.99, so
the fallback is always well conditioned; a slowly turning motion never gets near it.
"""


def initial_basis(heading_xy: jax.Array) -> jax.Array:
  """Basis U (3, 3) before any motion: columns u1 = (hx, hy, 0), u2 = (-hy, hx, 0), u3 = z.

  ``heading_xy`` (2,) is normalised first (fallback +x), so U is orthonormal and right-handed.
  """
  hx, hy = safe_normalise(jnp.asarray(heading_xy, jnp.float32), jnp.array([1.0, 0.0]))
  zero, one = jnp.zeros_like(hx), jnp.ones_like(hx)
  return jnp.array([[hx, -hy, zero], [hy, hx, zero], [zero, zero, one]])


def motion_basis(motion: jax.Array, prev_basis: jax.Array, eps: float = 1e-9) -> jax.Array:
  """Orthonormal U (3, 3) with first column the unit motion vector (Eq. 9: u1 = x_d,t - x_d,t-1).

  The completion follows the previous basis so that U turns smoothly with the motion:
  u2 = normalise(prev_u2 - (prev_u2 . u1) u1) (Gram-Schmidt), or prev_u3 projected the same
  way when prev_u2 is nearly parallel to u1; u3 = u1 x u2 (right-handed). When
  ||motion|| < eps (m) the previous basis is returned unchanged, with finite gradients.

  Args:
    motion: (3,) motion vector x_d,t - x_d,t-1, m (any scale; only its direction is used).
    prev_basis: (3, 3) previous orthonormal basis, columns u1, u2, u3.
    eps: norm below which the motion is treated as zero, m.
  """
  prev_u1, prev_u2, prev_u3 = prev_basis[:, 0], prev_basis[:, 1], prev_basis[:, 2]
  moving = safe_norm(motion, eps) >= eps
  u1 = safe_normalise(motion, prev_u1, eps)
  w2 = prev_u2 - jnp.dot(prev_u2, u1) * u1
  w3 = prev_u3 - jnp.dot(prev_u3, u1) * u1
  w = jnp.where(safe_norm(w2) < _PARALLEL_TOL, w3, w2)
  u2 = safe_normalise(w, prev_u2)
  u3 = jnp.cross(u1, u2)
  basis = jnp.stack([u1, u2, u3], axis=1)
  return jnp.where(moving, basis, prev_basis)


def damping(k: Any, zeta: Any) -> jax.Array:
  """Damping d = 2 zeta sqrt(k) of a stiffness ``k`` (N/m), N s/m (Eq. 12 text)."""
  return 2.0 * zeta * jnp.sqrt(k)


def stiffness_damping(basis: jax.Array, k_max: Any, k_min: Any, zeta: Any
                      ) -> tuple[jax.Array, jax.Array]:
  """Cartesian stiffness and damping (K, D), each (3, 3), of the self-tuning unit (Eq. 9-12).

  K = U diag(k_max, k_min, k_min) U^T (Eq. 9, 11), D = U diag(d_max, d_min, d_min) U^T
  (Eq. 10, 12) with d = 2 zeta sqrt(k). Constant profiles are k_max = k_min (K = k I).

  Args:
    basis: (3, 3) orthonormal U, first column the motion direction.
    k_max: stiffness along the motion, N/m. k_min: stiffness across it, N/m.
    zeta: damping ratio, -.
  """
  k_max, k_min = jnp.asarray(k_max, basis.dtype), jnp.asarray(k_min, basis.dtype)
  sigma_k = jnp.stack([k_max, k_min, k_min])
  sigma_d = damping(sigma_k, zeta)
  return (basis * sigma_k) @ basis.T, (basis * sigma_d) @ basis.T


def cartesian_force(K: jax.Array, D: jax.Array, x_des: jax.Array, x: jax.Array,  # noqa: N803
                    v_des: jax.Array, v: jax.Array) -> jax.Array:
  """Cartesian force F_c = K (x_d - x) + D (xd_dot - x_dot) (Eq. 3), (3,), N.

  Args:
    K: (3, 3) stiffness, N/m. D: (3, 3) damping, N s/m.
    x_des, x: (3,) desired and actual positions, m.
    v_des, v: (3,) desired and actual velocities, m/s.
  """
  return K @ (x_des - x) + D @ (v_des - v)
