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


def test_cross_and_adjugate_are_the_componentwise_formulas_bit_for_bit():
    """``cross`` (products of cyclic shifts) and ``_adjugate`` (one cross product of the
    rows' shifts) compute each component with the products and difference of the
    component-by-component formulas, so their values are those formulas' exactly."""
    a, b = jnp.asarray(X), jnp.asarray(X[::-1])
    by_component = jnp.stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ],
        axis=-1,
    )
    np.testing.assert_array_equal(la.cross(a, b), by_component)
    M = jnp.asarray(A)
    rows = [la.cross(M[:, (i + 1) % 3], M[:, (i + 2) % 3]) for i in range(3)]
    np.testing.assert_array_equal(la._adjugate(M), jnp.stack(rows, axis=-1))


def _traced_regularised_solve(M, rhs, rel):
    """The same value, differentiated by tracing its closed form (no custom rule)."""
    return la._regularised(M, rhs, rel)[0]


def _svd_regularised_solve(M, rhs, rel):
    """The definition, from NumPy's SVD: ``V diag(s / (s^2 + lambda^2)) U^T rhs``."""
    U, S, Vt = np.linalg.svd(M)
    lam = rel * S[0] if S[-1] < rel * S[0] else 0.0
    return Vt.T @ (S / (S * S + lam * lam) * (U.T @ rhs))


def _conditioned(rng, ratios):
    """A random 3x3 matrix with singular values ``s0 * ratios``."""
    U, S, Vt = np.linalg.svd(rng.normal(size=(3, 3)))
    return U @ np.diag(S[0] * np.asarray(ratios)) @ Vt


def test_regularised_solve_has_the_derivative_of_its_closed_form_in_both_modes():
    """The written-out derivative (``_regularised_solve_jvp``) against the traced one and a
    central difference of the SVD definition, in forward and reverse mode: where the
    solve is direct (well conditioned) and where it is regularised (``sigma_min`` below
    ``rel sigma_max``, ``lambda`` depending on ``M`` through ``sigma_max`` and on ``rel``).
    The regularised case is well posed here (``rel = 0.1``); with ``rel = 1e-6`` the
    regularised system's condition number is about ``1e12`` and neither derivative has
    more than a few digits."""
    rng = np.random.default_rng(7)
    for ratios, rel, direct in (((1.0, 0.6, 0.3), 1e-6, True), ((1.0, 0.5, 0.01), 0.1, False)):
        for _ in range(5):
            M, rhs = _conditioned(rng, ratios), rng.normal(size=3)
            dM, drhs, drel = rng.normal(size=(3, 3)), rng.normal(size=3), rel * rng.normal()
            args = (jnp.asarray(M), jnp.asarray(rhs), jnp.asarray(rel))
            tangents = (jnp.asarray(dM), jnp.asarray(drhs), jnp.asarray(drel))
            u, ill = la.regularised_solve(*args)
            assert bool(ill) is not direct
            _, written = jax.jvp(lambda *x: la.regularised_solve(*x)[0], args, tangents)
            _, traced = jax.jvp(_traced_regularised_solve, args, tangents)
            h = 1e-6
            central = (
                _svd_regularised_solve(M + h * dM, rhs + h * drhs, rel + h * drel)
                - _svd_regularised_solve(M - h * dM, rhs - h * drhs, rel - h * drel)
            ) / (2 * h)
            scale = np.max(np.abs(central))
            assert np.max(np.abs(np.asarray(written) - central)) < 1e-7 * scale
            np.testing.assert_allclose(written, traced, rtol=0, atol=1e-10 * scale)
            # reverse mode: <grad, tangent> is the directional derivative
            w = rng.normal(size=3)
            grads = jax.grad(lambda *x, w=w: jnp.dot(la.regularised_solve(*x)[0], w), argnums=(0, 1, 2))(*args)
            directional = sum(float(jnp.sum(g * t)) for g, t in zip(grads, tangents, strict=True))
            assert directional == pytest.approx(float(np.dot(written, w)), rel=1e-9, abs=1e-12 * scale)


def test_regularised_solve_value_is_the_closed_form_bit_for_bit_and_batches():
    """The custom rule leaves the value alone: ``u`` and the flag are the closed form's
    exactly, alone and under ``vmap``, and the batched derivative is each member's."""
    rng = np.random.default_rng(8)
    Ms = jnp.asarray(np.stack([_conditioned(rng, (1.0, 0.5, r)) for r in (0.3, 1e-9, 0.2, 1e-8)]))
    bs = jnp.asarray(rng.normal(size=(4, 3)))
    u, ill = jax.vmap(la.regularised_solve, in_axes=(0, 0, None))(Ms, bs, 1e-6)
    u0, ill0, _ = la._regularised(Ms, bs, 1e-6)
    np.testing.assert_array_equal(u, u0)
    assert ill.tolist() == ill0.tolist() == [False, True, False, True]
    g = jax.grad(lambda M: jnp.sum(jax.vmap(la.regularised_solve, in_axes=(0, 0, None))(M, bs, 1e-6)[0]))(Ms)
    for k in range(4):
        gk = jax.grad(lambda M, k=k: jnp.sum(la.regularised_solve(M, bs[k], 1e-6)[0]))(Ms[k])
        np.testing.assert_allclose(g[k], gk, rtol=1e-12)


def test_regularised_solve_derivative_is_zero_not_nan_where_there_is_no_inverse():
    """Where the value is zeros (a zero matrix, an infinite entry) its derivative is zero
    in both modes; traced through the closed form it is NaN (0 times the infinite
    reciprocal of a zero determinant, in the branch not taken). A rank-one matrix is
    regularised and its derivative finite."""
    b = jnp.array([1.0, 2.0, 3.0])
    for M in (jnp.zeros((3, 3)), jnp.eye(3).at[0, 0].set(jnp.inf)):
        g = jax.grad(lambda M: jnp.sum(la.regularised_solve(M, b, 1e-6)[0]))(M)
        np.testing.assert_array_equal(g, np.zeros((3, 3)))
        _, t = jax.jvp(lambda M: la.regularised_solve(M, b, 1e-6)[0], (M,), (jnp.ones((3, 3)),))
        np.testing.assert_array_equal(t, np.zeros(3))
        assert np.isnan(np.asarray(jax.grad(lambda M: jnp.sum(_traced_regularised_solve(M, b, 1e-6)))(M))).any()
    rank_one = jnp.outer(jnp.array([1.0, 0.0, 0.0]), jnp.array([0.0, 1.0, 0.0]))
    assert np.all(np.isfinite(jax.grad(lambda M: jnp.sum(la.regularised_solve(M, b, 1e-6)[0]))(rank_one)))


def test_regularised_solve_reverse_mode_program_is_a_fraction_of_the_traced_one():
    """What the written-out derivative is for: the reverse-mode program of a solve, in
    instructions of XLA's optimised HLO, is less than half the traced closed form's
    (observed 1,619 against 3,942, and 45 kernels against 140), and so is a CAFHC
    sample's (docs/benchmarks.md). The forward programs are the same size."""
    M, b = jnp.asarray(_conditioned(np.random.default_rng(9), (1.0, 0.5, 0.2))), jnp.ones(3)

    def instructions(f):
        text = jax.jit(f).lower(M).compile().as_text()
        return sum(1 for line in text.splitlines() if " = " in line)

    def cost(solve):
        return lambda M: jnp.sum(solve(M, b, 1e-6))

    written = cost(lambda *x: la.regularised_solve(*x)[0])
    traced = cost(_traced_regularised_solve)
    assert instructions(written) == instructions(traced)
    assert instructions(jax.grad(written)) < 0.5 * instructions(jax.grad(traced))
