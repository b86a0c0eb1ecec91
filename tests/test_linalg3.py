"""Closed-form 3x3 algebra and table look-up against NumPy's library routines."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rlvsim import linalg3 as la
from rlvsim.environment.tables import interp, segment_index

RNG = np.random.default_rng(3)
A = RNG.normal(size=(50, 3, 3))
X = RNG.normal(size=(50, 3))


def test_products_and_cross():
    np.testing.assert_allclose(la.mv(A, X), np.einsum("bij,bj->bi", A, X), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(la.mtv(A, X), np.einsum("bji,bj->bi", A, X), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(la.mm(A, A), A @ A, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(la.cross(X, X[::-1]), np.cross(X, X[::-1]), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(la.det(A), np.linalg.det(A), rtol=1e-12, atol=1e-14)


def test_inverse_and_solve():
    np.testing.assert_allclose(la.inv(A), np.linalg.inv(A), rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(la.solve(A, X), np.linalg.solve(A, X[..., None])[..., 0], rtol=1e-9, atol=1e-11)


def test_singular_values():
    sv = np.linalg.svd(A, compute_uv=False)
    np.testing.assert_allclose(la.singular_values(A), sv, rtol=1e-11)
    # graded matrices: the small singular values far better than the sqrt(eps) sigma_max of the
    # eigenvalue route (5e-6 for sigma_max = 1)
    for d in ([1.0, 1e-3, 1e-9], [1e4, 1.0, 1e-8], [1.0, 1.0, 1e-12]):
        Q1, _ = np.linalg.qr(RNG.normal(size=(3, 3)))
        Q2, _ = np.linalg.qr(RNG.normal(size=(3, 3)))
        M = Q1 @ np.diag(d) @ Q2
        # the rotated matrix itself is rounded to eps sigma_max: that much absolute error is allowed
        np.testing.assert_allclose(
            la.singular_values(jnp.asarray(M)), np.linalg.svd(M, compute_uv=False), rtol=1e-6, atol=1e-14 * max(d)
        )
    # a repeated eigenvalue (the degenerate branch) and a rank-deficient matrix
    np.testing.assert_allclose(la.singular_values(jnp.eye(3) * 2.0), [2.0, 2.0, 2.0], rtol=1e-15)
    np.testing.assert_allclose(
        la.singular_values(jnp.diag(jnp.array([3.0, 1.0, 0.0]))), [3.0, 1.0, 0.0], rtol=1e-15, atol=1e-300
    )


def test_regularised_solve_matches_the_svd_definition():
    for M, b in zip(A[:10], X[:10], strict=True):
        u, ill = la.regularised_solve(jnp.asarray(M), jnp.asarray(b), 1e-6)
        assert not bool(ill)
        np.testing.assert_allclose(u, np.linalg.solve(M, b), rtol=1e-9)
    M = np.diag([1.0, 1e-3, 1e-9])  # sigma_min / sigma_max = 1e-9 < 1e-6: Tikhonov
    b = np.array([1.0, 1.0, 1.0])
    u, ill = la.regularised_solve(jnp.asarray(M), jnp.asarray(b), 1e-6)
    assert bool(ill)
    U, S, Vt = np.linalg.svd(M)
    lam = 1e-6 * S[0]
    expected = Vt.T @ (S / (S * S + lam * lam) * (U.T @ b))
    np.testing.assert_allclose(u, expected, rtol=1e-9)


def test_regularised_solve_counts_a_zero_or_non_finite_matrix_and_stays_finite():
    b = jnp.array([1.0, 2.0, 3.0])
    for M in (jnp.zeros((3, 3)), jnp.full((3, 3), jnp.nan), jnp.eye(3).at[0, 0].set(jnp.inf)):
        u, ill = la.regularised_solve(M, b, 1e-6)
        assert bool(ill), M
        np.testing.assert_array_equal(u, np.zeros(3))
    u, ill = la.regularised_solve(jnp.eye(3), jnp.array([1.0, jnp.nan, 0.0]), 1e-6)  # a NaN right-hand side
    assert bool(ill) and np.all(np.isfinite(u))
    # rank one: regularised, finite, and the least-squares direction
    M = jnp.outer(jnp.array([1.0, 0.0, 0.0]), jnp.array([0.0, 1.0, 0.0]))
    u, ill = la.regularised_solve(M, b, 1e-6)
    assert bool(ill) and np.all(np.isfinite(u)) and float(u[1]) == pytest.approx(1.0, rel=1e-9)
    # batched: one bad member does not spoil the others
    Ms = jnp.stack([jnp.eye(3), jnp.zeros((3, 3))])
    u, ill = jax.vmap(la.regularised_solve, in_axes=(0, None, None))(Ms, b, 1e-6)
    assert ill.tolist() == [False, True]
    np.testing.assert_array_equal(u[0], b)
    np.testing.assert_array_equal(u[1], np.zeros(3))


def test_vmap_and_grad():
    f = jax.vmap(la.solve)
    np.testing.assert_allclose(f(jnp.asarray(A), jnp.asarray(X)), la.solve(A, X), rtol=1e-13)
    g = jax.grad(lambda s: la.det(jnp.asarray(A[0]) * s))(1.0)
    assert float(g) == pytest.approx(3.0 * np.linalg.det(A[0]), rel=1e-12)


def test_segment_index_and_interp_match_numpy():
    knots = np.array([0.0, 1.0, 2.5, 4.0, 10.0])
    x = np.array([-3.0, 0.0, 0.5, 1.0, 2.5, 3.9, 4.0, 9.99, 10.0, 12.0])
    expected = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, len(knots) - 2)
    np.testing.assert_array_equal(segment_index(x, knots), expected)
    fp = np.array([1.0, -2.0, 0.5, 3.0, 7.0])
    for xi in x:
        assert float(interp(xi, knots, fp)) == pytest.approx(np.interp(xi, knots, fp), rel=1e-15, abs=1e-15)
    table = np.stack([fp, 2 * fp, fp - 1])  # several columns share one search
    np.testing.assert_allclose(interp(3.0, knots, table), [np.interp(3.0, knots, r) for r in table], rtol=1e-15)
    assert float(interp(5.0, np.array([2.0]), np.array([4.0]))) == 4.0  # one knot: constant


def test_norm_is_the_plain_norm_with_a_zero_derivative_at_zero():
    """``la.norm``: the value of ``sqrt(sum(a * a))`` bit for bit, its derivative away from 0
    (forward and reverse), and 0 at 0, where ``jnp.sqrt``'s is NaN in both modes."""
    a = jnp.asarray(np.random.default_rng(1).standard_normal((3, 5)))
    assert la.norm(a, axis=None) == jnp.sqrt(jnp.sum(a**2))
    np.testing.assert_array_equal(la.norm(a), jnp.sqrt(jnp.sum(a * a, axis=-1)))
    t = jnp.ones_like(a)
    _, jvp = jax.jvp(lambda x: la.norm(x, axis=None), (a,), (t,))
    assert float(jvp) == pytest.approx(float(jnp.sum(a) / jnp.linalg.norm(a)), rel=1e-14)
    np.testing.assert_allclose(jax.grad(lambda x: la.norm(x, axis=None))(a), a / jnp.linalg.norm(a), rtol=1e-14)
    zero = jnp.zeros(3)
    plain = jax.jvp(lambda x: jnp.sqrt(jnp.sum(x * x)), (zero,), (jnp.ones(3),))[1]
    assert np.isnan(plain)  # what la.norm is for
    assert jax.jvp(la.norm, (zero,), (jnp.ones(3),))[1] == 0.0
    np.testing.assert_array_equal(jax.grad(la.norm)(zero), zero)
    assert la.norm(zero) == 0.0
