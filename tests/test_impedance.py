"""Tests of the self-tuning impedance unit (Eq. 9-12) and the Cartesian force law (Eq. 3)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import safe_math
from mjx_explorer.control import impedance

K_MAX, K_MIN, ZETA = 1000.0, 300.0, 0.7


def _random_motions(n, seed=0):
  return np.random.default_rng(seed).normal(size=(n, 3)).astype(np.float32)


def _assert_orthonormal_right_handed(u):
  u = np.asarray(u, np.float64)
  np.testing.assert_allclose(u.T @ u, np.eye(3), atol=1e-5)
  assert np.linalg.det(u) == pytest.approx(1.0, abs=1e-5)


def test_initial_basis_columns():
  h = np.array([0.6, 0.8], np.float32)
  u = np.asarray(impedance.initial_basis(h))
  np.testing.assert_allclose(u[:, 0], [0.6, 0.8, 0.0], atol=1e-6)
  np.testing.assert_allclose(u[:, 1], [-0.8, 0.6, 0.0], atol=1e-6)
  np.testing.assert_allclose(u[:, 2], [0.0, 0.0, 1.0], atol=1e-6)
  _assert_orthonormal_right_handed(u)


@pytest.mark.parametrize("seed", range(4))
def test_basis_orthonormal_first_column_along_motion(seed):
  prev = impedance.initial_basis(jnp.array([1.0, 0.0]))
  for motion in _random_motions(8, seed):
    u = np.asarray(impedance.motion_basis(jnp.asarray(motion), prev))
    _assert_orthonormal_right_handed(u)
    np.testing.assert_allclose(u[:, 0], motion / np.linalg.norm(motion), atol=1e-6)
    prev = u


def test_basis_parallel_fallback():
  """Motion along the previous u2: u2 comes from the previous u3, still orthonormal."""
  prev = impedance.initial_basis(jnp.array([1.0, 0.0]))
  u = np.asarray(impedance.motion_basis(jnp.array([0.0, 1.0, 0.0]), prev))
  _assert_orthonormal_right_handed(u)
  np.testing.assert_allclose(u[:, 0], [0, 1, 0], atol=1e-6)
  np.testing.assert_allclose(np.abs(u[:, 1]), [0, 0, 1], atol=1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_stiffness_damping_eigen(seed):
  prev = impedance.initial_basis(jnp.array([1.0, 0.0]))
  motion = _random_motions(1, seed)[0]
  u = impedance.motion_basis(jnp.asarray(motion), prev)
  k, d = (np.asarray(a, np.float64) for a in impedance.stiffness_damping(u, K_MAX, K_MIN, ZETA))
  d_max, d_min = 2 * ZETA * np.sqrt(K_MAX), 2 * ZETA * np.sqrt(K_MIN)
  for mat, (hi, lo) in ((k, (K_MAX, K_MIN)), (d, (d_max, d_min))):
    np.testing.assert_allclose(mat, mat.T, atol=1e-4)
    w, v = np.linalg.eigh(mat)
    np.testing.assert_allclose(w, [lo, lo, hi], rtol=1e-5)
    assert np.all(w > 0)
    principal = v[:, -1]
    assert abs(principal @ motion / np.linalg.norm(motion)) == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize("k", [1000.0, 300.0])
def test_constant_profile_isotropic(k):
  u = impedance.motion_basis(jnp.array([0.3, -0.2, 0.1]), jnp.eye(3))
  stiff, damp = impedance.stiffness_damping(u, k, k, ZETA)
  np.testing.assert_allclose(stiff, k * np.eye(3), rtol=1e-5, atol=1e-3)
  np.testing.assert_allclose(damp, 2 * ZETA * np.sqrt(k) * np.eye(3), rtol=1e-5, atol=1e-4)


def test_slowly_turning_motion_no_jumps():
  """Motion turning 1 deg per step through both poles (+-z): every column turns O(1 deg)."""
  step = jax.jit(impedance.motion_basis)
  axis = np.array([0.1, 1.0, 0.05]) / np.linalg.norm([0.1, 1.0, 0.05])
  start = np.cross(axis, [1.0, 0.0, 0.0])
  start /= np.linalg.norm(start)
  prev = np.asarray(impedance.initial_basis(jnp.array([1.0, 0.0])))
  prev = np.asarray(step(jnp.asarray(start, jnp.float32), jnp.asarray(prev)))
  max_turn = 0.0
  for i in range(1, 361):
    a = np.deg2rad(i)
    motion = (start * np.cos(a) + np.cross(axis, start) * np.sin(a)).astype(np.float32)
    u = np.asarray(step(jnp.asarray(motion), jnp.asarray(prev)))
    _assert_orthonormal_right_handed(u)
    cosines = np.clip(np.sum(u * prev, axis=0), -1.0, 1.0)
    max_turn = max(max_turn, float(np.rad2deg(np.arccos(cosines)).max()))
    prev = u
  assert max_turn < 2.0, max_turn


def test_zero_motion_keeps_basis():
  prev = impedance.motion_basis(jnp.array([1.0, 2.0, 0.5]), jnp.eye(3))
  for motion in (jnp.zeros(3), jnp.full(3, 1e-12)):
    np.testing.assert_array_equal(impedance.motion_basis(motion, prev), prev)


def test_cartesian_force_matches_numpy():
  rng = np.random.default_rng(3)
  u = impedance.motion_basis(jnp.asarray(rng.normal(size=3), jnp.float32), jnp.eye(3))
  k, d = impedance.stiffness_damping(u, K_MAX, K_MIN, ZETA)
  x_des, x, v_des, v = rng.normal(size=(4, 3)).astype(np.float32) * 0.05
  got = impedance.cartesian_force(k, d, x_des, x, v_des, v)
  kn, dn = np.asarray(k, np.float64), np.asarray(d, np.float64)
  want = kn @ (x_des - x) + dn @ (v_des - v)
  np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-4)


def test_vmap_equals_loop():
  motions = jnp.asarray(_random_motions(16, seed=7))
  prev = impedance.initial_basis(jnp.array([0.0, 1.0]))
  k_max = jnp.linspace(400.0, 1500.0, 16)

  def one(motion, kmx):
    u = impedance.motion_basis(motion, prev)
    return (u,) + impedance.stiffness_damping(u, kmx, K_MIN, ZETA)

  batched = jax.jit(jax.vmap(one))(motions, k_max)
  for i in range(16):
    single = one(motions[i], k_max[i])
    for b, s in zip(batched, single):
      np.testing.assert_allclose(b[i], s, rtol=1e-5, atol=1e-4)


def test_grad_finite_through_zero_motion():
  prev = impedance.initial_basis(jnp.array([0.6, 0.8]))

  def loss(motion, k_min):
    k, d = impedance.stiffness_damping(impedance.motion_basis(motion, prev), K_MAX, k_min, ZETA)
    return jnp.sum(k * k) + jnp.sum(d)

  g_motion, g_k = jax.grad(loss, argnums=(0, 1))(jnp.zeros(3), 300.0)
  assert np.all(np.isfinite(g_motion)) and np.isfinite(g_k)
  np.testing.assert_array_equal(g_motion, 0.0)
  g_moving = jax.grad(loss)(jnp.array([0.0, 0.0, 1e-3]), 300.0)
  assert np.all(np.isfinite(g_moving))


def test_safe_normalise_grad_at_zero():
  g = jax.grad(lambda v: jnp.sum(safe_math.safe_normalise(v, jnp.ones(2))))(jnp.zeros(2))
  np.testing.assert_array_equal(g, 0.0)
  g_norm = jax.grad(safe_math.safe_norm)(jnp.zeros(3))
  np.testing.assert_array_equal(g_norm, 0.0)
