"""Closed-form algebra on 3-vectors and 3x3 matrices, written as elementwise code.

The engine's inner loop works on tiny arrays. On a CPU, XLA turns ``A @ x`` into a
call to a matrix kernel and ``jnp.linalg.solve`` or ``svd`` into LAPACK calls, each
with a fixed cost far above its arithmetic, and under ``vmap`` the LAPACK calls are
looped over the batch. Written as broadcasts, products and sums instead, the same
operations fuse with their neighbours into a few loop kernels. (Writing them out as
slices and additions is slower: XLA then fuses so much that it recomputes shared
intermediate values in every consumer; the sums keep them materialised.) Results agree with
the library routines to round-off (tests/test_linalg3.py).

All functions take arrays whose last axes are the vector (3,) or matrix (3, 3)
axes; they work unchanged under ``jit``, ``vmap`` and ``grad``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "mv",
    "mtv",
    "mm",
    "dot",
    "norm",
    "cross",
    "det",
    "inv",
    "solve",
    "sym_eigvals",
    "singular_values",
    "regularised_solve",
]


def mv(A, x):
    """``A @ x``."""
    return jnp.sum(A * x[..., None, :], axis=-1)


def mtv(A, x):
    """``A.T @ x``."""
    return jnp.sum(A * x[..., :, None], axis=-2)


def mm(A, B):
    """``A @ B``."""
    return jnp.sum(A[..., :, :, None] * B[..., None, :, :], axis=-2)


def dot(a, b):
    return jnp.sum(a * b, axis=-1)


def norm(a, axis=-1):
    """``sqrt(sum(a * a, axis))`` (``axis=None``: over every element), with a zero derivative
    at ``a = 0``, the subgradient of 0. ``jnp.sqrt``'s derivative is infinite at 0, and a
    zero tangent or cotangent times it is NaN: forward mode through a norm of a zero vector
    (an adaptive law's parameters at their start, a tracking error at a trim point) would
    carry NaN into the whole run. The value is the plain expression's, bit for bit."""
    s = jnp.sum(a * a, axis=axis)
    positive = s > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, s, 1.0)), 0.0)


def _shift(a, k, axis=-1):
    """The components of ``a`` ``k`` places on along ``axis`` (indices mod 3): ``k = 1``
    gives ``(a1, a2, a0)``, ``k = 2`` gives ``(a2, a0, a1)``."""
    n = a.shape[axis]
    head = jax.lax.slice_in_dim(a, k, n, axis=axis)
    return jnp.concatenate([head, jax.lax.slice_in_dim(a, 0, k, axis=axis)], axis=axis)


def cross(a, b):
    """``a x b``: component ``i`` is ``a[i+1] b[i+2] - a[i+2] b[i+1]`` (indices mod 3), as
    whole-vector products of the cyclic shifts of ``a`` and ``b``."""
    return _shift(a, 1) * _shift(b, 2) - _shift(a, 2) * _shift(b, 1)


def _adjugate(A):
    """The adjugate of ``A``: its columns are the cofactor rows ``A[i+1] x A[i+2]``, the
    cross products of the rows' cyclic shifts, taken in one product."""
    return jnp.swapaxes(cross(_shift(A, 1, axis=-2), _shift(A, 2, axis=-2)), -1, -2)


def det(A):
    return dot(A[..., 0, :], cross(A[..., 1, :], A[..., 2, :]))


def inv(A):
    """Inverse by the adjugate (no pivoting: for well-conditioned 3x3 matrices)."""
    return _adjugate(A) / det(A)[..., None, None]


def _cramer(adj, d, b):
    """``A^-1 b`` from ``A``'s adjugate and determinant."""
    return mv(adj, b) / d[..., None]


def solve(A, b):
    """``A^-1 b`` by Cramer's rule."""
    return _cramer(_adjugate(A), det(A), b)


def sym_eigvals(S):
    """Eigenvalues of a symmetric 3x3 matrix, descending (closed form, trigonometric).

    Smith's method: ``S = q I + p B`` with ``det(B) / 2 = cos(3 phi)``.
    """
    s00, s11, s22 = S[..., 0, 0], S[..., 1, 1], S[..., 2, 2]
    s01, s02, s12 = S[..., 0, 1], S[..., 0, 2], S[..., 1, 2]
    q = (s00 + s11 + s22) / 3.0
    p1 = s01 * s01 + s02 * s02 + s12 * s12
    d0, d1, d2 = s00 - q, s11 - q, s22 - q
    p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
    p = jnp.sqrt(p2 / 6.0)
    safe_p = jnp.where(p > 0.0, p, 1.0)
    eye3 = jnp.eye(3, dtype=S.dtype)
    B = (S - q[..., None, None] * eye3) / safe_p[..., None, None]
    r = jnp.clip(det(B) / 2.0, -1.0, 1.0)
    phi = jnp.arccos(r) / 3.0
    l1 = q + 2.0 * p * jnp.cos(phi)
    l3 = q + 2.0 * p * jnp.cos(phi + 2.0 * jnp.pi / 3.0)
    l2 = 3.0 * q - l1 - l3
    degenerate = p <= 0.0
    return jnp.stack(
        [jnp.where(degenerate, q, l1), jnp.where(degenerate, q, l2), jnp.where(degenerate, q, l3)], axis=-1
    )


def singular_values(M):
    """Singular values of a 3x3 matrix, descending, each to high relative accuracy.

    The largest comes from the eigenvalues of ``M^T M`` (``sym_eigvals``, accurate for
    the largest one). The other two come from the invariants of ``M^T M`` that need no
    cancellation: ``lambda2 lambda3 = det(M)^2 / lambda1`` and
    ``lambda2 + lambda3 = (|adj M|_F^2 - lambda2 lambda3) / lambda1``, then the roots of
    that quadratic (the smaller as product over larger). Directly from the eigenvalues,
    the smallest singular value would carry an absolute error of about
    ``sqrt(eps) sigma_max``, which is what a condition test cannot afford.
    """
    l1 = jnp.maximum(sym_eigvals(mm(jnp.swapaxes(M, -1, -2), M))[..., 0], 0.0)
    adj = _adjugate(M)
    I2 = jnp.sum(adj * adj, axis=(-2, -1))
    d = det(M)
    safe_l1 = jnp.where(l1 > 0.0, l1, 1.0)
    prod = d * d / safe_l1
    total = jnp.maximum((I2 - prod) / safe_l1, 0.0)
    disc = jnp.maximum(total * total - 4.0 * prod, 0.0)
    l2 = 0.5 * (total + jnp.sqrt(disc))
    l3 = jnp.where(l2 > 0.0, prod / jnp.where(l2 > 0.0, l2, 1.0), 0.0)
    lam = jnp.stack([l1, l2, jnp.minimum(l3, l2)], axis=-1)
    return jnp.where((l1 > 0.0)[..., None], jnp.sqrt(jnp.maximum(lam, 0.0)), 0.0)


def _regularised(M, rhs, rel_threshold):
    """``regularised_solve``'s value, its flag and the intermediate values its derivative
    reuses."""
    sv = singular_values(M)
    usable = (sv[..., 0] > 0.0) & jnp.all(jnp.isfinite(M), axis=(-2, -1)) & jnp.all(jnp.isfinite(rhs), axis=-1)
    ill = sv[..., 2] < rel_threshold * sv[..., 0]
    lam = jnp.where(ill, rel_threshold * sv[..., 0], 0.0)
    MtM = mm(jnp.swapaxes(M, -1, -2), M)
    reg = MtM + (lam * lam)[..., None, None] * jnp.eye(3, dtype=M.dtype)
    adj_reg, det_reg = _adjugate(reg), det(reg)
    u_reg = _cramer(adj_reg, det_reg, mtv(M, rhs))
    M_direct = jnp.where(ill[..., None, None], jnp.eye(3, dtype=M.dtype), M)
    adj_direct, det_direct = _adjugate(M_direct), det(M_direct)
    u_direct = _cramer(adj_direct, det_direct, rhs)
    u = jnp.where(ill[..., None], u_reg, u_direct)
    finite = jnp.all(jnp.isfinite(u), axis=-1)
    reg_finite = usable & jnp.all(jnp.isfinite(u_reg), axis=-1)
    bad = ~(usable & finite)
    u = jnp.where(bad[..., None], jnp.where(reg_finite[..., None], u_reg, 0.0), u)
    parts = dict(
        sv=sv,
        ill=ill,
        lam=lam,
        MtM=MtM,
        adj_reg=adj_reg,
        det_reg=det_reg,
        u_reg=u_reg,
        adj_direct=adj_direct,
        det_direct=det_direct,
        u_direct=u_direct,
        bad=bad,
        usable=usable,
        reg_finite=reg_finite,
    )
    return u, ill | bad, parts


@jax.custom_jvp
def regularised_solve(M, rhs, rel_threshold):
    """Solve ``M u = rhs``; if ``sigma_min < rel_threshold sigma_max`` use Tikhonov
    regularisation with ``lambda = rel_threshold sigma_max``:
    ``u = (M^T M + lambda^2 I)^-1 M^T rhs``. Returns ``(u, regularised)``.

    A matrix with no usable inverse counts as ill conditioned (``regularised`` true)
    too: a zero matrix (``sigma_max = 0``), a matrix or right-hand side with a NaN or an
    infinity, and any case where the solution is not finite. Then ``u`` is the
    regularised solution where that is finite, else zeros (no command rather than NaN).

    Its derivative is written out (``_regularised_solve_jvp``) rather than traced through
    the closed-form singular values and the two Cramer solves: the traced one made up
    most of a controller sample's reverse-mode program."""
    u, flag, _ = _regularised(M, rhs, rel_threshold)
    return u, flag


def _top_singular_vector(MtM, l1):
    """A unit eigenvector of the symmetric ``M^T M`` for its largest eigenvalue ``l1``:
    the longest column of the adjugate of ``M^T M - l1 I`` (each column is a multiple of
    it where ``l1`` is simple); zeros where ``l1`` is repeated (no column stands out)."""
    adj = _adjugate(MtM - l1[..., None, None] * jnp.eye(3, dtype=MtM.dtype))
    lengths = jnp.sum(adj * adj, axis=-2)
    k = jnp.argmax(lengths, axis=-1)
    col = jnp.take_along_axis(adj, k[..., None, None], axis=-1)[..., 0]
    n2 = jnp.take_along_axis(lengths, k[..., None], axis=-1)[..., 0]
    positive = n2 > 0.0
    return jnp.where(positive[..., None], col / jnp.sqrt(jnp.where(positive, n2, 1.0))[..., None], 0.0)


@regularised_solve.defjvp
def _regularised_solve_jvp(primals, tangents):
    """The derivative of ``regularised_solve``, from its two linear systems:
    direct, ``M du = drhs - dM u``; regularised, with ``A = M^T M + lambda^2 I``,
    ``A du = dM^T rhs + M^T drhs - (dM^T M + M^T dM) u - 2 lambda dlambda u``, where
    ``dlambda = drel sigma_max + rel dsigma_max`` and ``dsigma_max = (M v)^T dM v / sigma_max``
    (``v`` the top right singular vector). Where ``sigma_max`` is repeated its derivative
    is taken as zero (``v`` zero: the largest singular value has no derivative there).
    Where the value is zeros (no usable inverse) the derivative is zero, and the systems
    are solved with the identity in place of a singular matrix, so that no infinity
    enters the derivative through a branch not taken. The flag is piecewise constant."""
    M, rhs, rel = primals
    dM, drhs, drel = tangents
    u, flag, q = _regularised(M, rhs, rel)
    eye = jnp.eye(3, dtype=M.dtype)
    # the values that multiply a tangent, with zeros in place of any that are not finite
    # where the value does not use them (a zero times an infinity would be NaN)
    usable, ill, reg_ok = q["usable"], q["ill"], q["reg_finite"]
    direct = ~q["bad"] & ~ill
    M_t = jnp.where(usable[..., None, None], M, 0.0)
    rhs_t = jnp.where(usable[..., None], rhs, 0.0)
    u_direct = jnp.where(direct[..., None], q["u_direct"], 0.0)
    u_reg = jnp.where(reg_ok[..., None], q["u_reg"], 0.0)
    # the two systems' matrices are solved with the adjugates and determinants the value
    # used (the identity's, I and 1, where a branch is not taken)
    du_direct = _cramer(
        jnp.where(direct[..., None, None], q["adj_direct"], eye),
        jnp.where(direct, q["det_direct"], 1.0),
        drhs - mv(dM, u_direct),
    )
    s1 = jnp.where(usable, q["sv"][..., 0], 0.0)
    v1 = _top_singular_vector(jnp.where(usable[..., None, None], q["MtM"], 0.0), s1 * s1)
    positive = s1 > 0.0
    dsigma = jnp.where(positive, dot(mv(M_t, v1), mv(dM, v1)) / jnp.where(positive, s1, 1.0), 0.0)
    dlam = jnp.where(ill & usable, drel * s1 + rel * dsigma, 0.0)
    r = (
        mtv(dM, rhs_t)
        + mtv(M_t, drhs)
        - mtv(dM, mv(M_t, u_reg))
        - mtv(M_t, mv(dM, u_reg))
        - (2.0 * jnp.where(usable, q["lam"], 0.0) * dlam)[..., None] * u_reg
    )
    du_reg = _cramer(jnp.where(reg_ok[..., None, None], q["adj_reg"], eye), jnp.where(reg_ok, q["det_reg"], 1.0), r)
    du = jnp.where(ill[..., None], du_reg, du_direct)
    du = jnp.where(q["bad"][..., None], jnp.where(reg_ok[..., None], du_reg, 0.0), du)
    return (u, flag), (du, np.zeros(np.shape(flag), dtype=jax.dtypes.float0))
