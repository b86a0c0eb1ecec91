"""The matrix P_i of the tracking controller, eq. (26), and of eq. (53) (NumPy/SciPy).

Setup work done once before a run, not traced. Per channel i the tracking error
``E = (e, edot)`` with ``e = y_d - y`` obeys ``Edot = A E + B (...)`` (eq. 29, 33)
with, from eq. (24) and NOTES.md item 11, ``K = [k2, k1]``, ``K E = k2 e + k1 edot``
and ``p(s) = s^2 + k1 s + k2``:

    A = [[0, 1], [-k2, -k1]],   B = [[0], [1]]                  (``error_dynamics``)

``P = P^T > 0`` solves (eq. 26), with ``rho, r > 0`` and ``Q = Q^T > 0``:

    P A + A^T P + Q + P B (1/rho^2 - 2/r) B^T P = 0.

``solve_tracking_riccati`` treats the three signs of ``c = 1/rho^2 - 2/r``:

* ``c = 0`` (``r = 2 rho^2``, the paper's choice, NOTES.md item 10; taken as zero
  within 8 ulps of ``1/rho^2``): the Lyapunov equation ``A^T P + P A = -Q``, which
  is also eq. (53) of the stabilisation controller;
* ``c < 0``: a standard CARE ``A^T P + P A - P B R^-1 B^T P + Q = 0`` with
  ``R = 1/(2/r - 1/rho^2)`` (``scipy.linalg.solve_continuous_are``);
* ``c > 0``: the H-infinity-type equation. Its stabilising solution (``A + c B B^T P``
  Hurwitz) is ``P = X2 X1^-1`` from the stable invariant subspace ``[X1; X2]`` of the
  Hamiltonian ``H = [[A, c B B^T], [-Q, -A^T]]``; it exists only when H has no
  eigenvalue on the imaginary axis and X1 is invertible (for ``Q = C^T C``: when
  ``||C (sI - A)^-1 B||_inf < 1/sqrt(c)``). Otherwise a ``ValueError`` names rho, r.

Every branch returns the residual (max abs of the left side) and requires P
symmetric positive definite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["error_dynamics", "RiccatiSolution", "solve_tracking_riccati", "riccati_residual", "lyapunov_PB", "care"]


def error_dynamics(k1: float, k2: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A (2,2), B (2,1))`` of the tracking-error dynamics for ``p(s) = s^2 + k1 s + k2``.

    ``k1`` (1/s) multiplies ``edot``, ``k2`` (1/s^2) multiplies ``e`` (eq. 24,
    Table 2: (k_i1, k_i2) = (5, 40), (5, 25), (5, 30)). A second-order p(s) is
    Hurwitz exactly when both coefficients are > 0; otherwise ``ValueError``.
    """
    k1, k2 = float(k1), float(k2)
    if not (np.isfinite(k1) and np.isfinite(k2) and k1 > 0.0 and k2 > 0.0):
        raise ValueError(
            f"error_dynamics: p(s) = s^2 + k1 s + k2 with k1 = {k1:g}, k2 = {k2:g} is not Hurwitz; "
            "allowed: k1 > 0 and k2 > 0 (both finite)"
        )
    A = np.array([[0.0, 1.0], [-k2, -k1]])
    B = np.array([[0.0], [1.0]])
    return A, B


@dataclass(frozen=True)
class RiccatiSolution:
    """Solution of eq. (26): ``P`` (n,n) symmetric positive definite.

    ``residual``: max abs entry of ``P A + A^T P + Q + c P B B^T P`` (units of Q);
    ``kind``: ``"lyapunov"`` (c = 0) or ``"riccati"`` (c != 0); ``eigenvalues``: of P,
    ascending; ``coefficient``: ``c = 1/rho^2 - 2/r``.
    """

    P: np.ndarray
    residual: float
    kind: str
    eigenvalues: np.ndarray
    coefficient: float = 0.0


def riccati_residual(P, A, B, Q, coefficient: float) -> np.ndarray:
    """The left side of eq. (26), ``P A + A^T P + Q + c P B B^T P``."""
    PB = P @ B
    return P @ A + A.T @ P + Q + coefficient * (PB @ PB.T)


def _as_inputs(A, B, Q, rho, r):
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float)
    B = B.reshape(-1, 1) if B.ndim == 1 else B
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or Q.shape != (n, n):
        raise ValueError(
            f"solve_tracking_riccati: shapes A {A.shape}, B {B.shape}, Q {Q.shape} do not fit "
            "(A n x n, B n x m, Q n x n)"
        )
    for name, v in (("rho", rho), ("r", r)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"solve_tracking_riccati: {name} must be > 0, got {v!r}")
    if not np.allclose(Q, Q.T, rtol=1e-12, atol=0.0):
        raise ValueError("solve_tracking_riccati: Q must be symmetric")
    if np.linalg.eigvalsh(Q).min() <= 0.0:
        raise ValueError(
            f"solve_tracking_riccati: Q must be positive definite (eigenvalues {np.linalg.eigvalsh(Q).tolist()})"
        )
    return A, B, 0.5 * (Q + Q.T), n


def _stable_subspace_solution(A, B, Q, c, rho, r, n):
    H = np.block([[A, c * (B @ B.T)], [-Q, -A.T]])
    ev = np.linalg.eigvals(H)
    scale = max(1.0, np.abs(H).max())
    if np.abs(ev.real).min() <= 1e-10 * scale:
        raise ValueError(
            f"solve_tracking_riccati: no stabilising solution for rho = {rho:g}, r = {r:g} "
            f"(1/rho^2 - 2/r = {c:g} > 0): the Hamiltonian has eigenvalues on the imaginary axis, i.e. the "
            "attenuation level rho is below what A, B, Q allow; increase rho or decrease r"
        )
    T, Z, sdim = sla.schur(H, output="real", sort="lhp")
    if sdim != n:
        raise ValueError(
            f"solve_tracking_riccati: the Hamiltonian for rho = {rho:g}, r = {r:g} has {sdim} stable "
            f"eigenvalues, {n} are needed"
        )
    X1, X2 = Z[:n, :n], Z[n:, :n]
    if np.linalg.cond(X1) > 1e12:
        raise ValueError(
            f"solve_tracking_riccati: no stabilising solution for rho = {rho:g}, r = {r:g} "
            f"(1/rho^2 - 2/r = {c:g} > 0): the stable invariant subspace of the Hamiltonian is not a graph "
            "(X1 singular); increase rho or decrease r"
        )
    return np.linalg.solve(X1.T, X2.T).T


def solve_tracking_riccati(A, B, Q, rho: float, r: float) -> RiccatiSolution:
    """Solve eq. (26) ``P A + A^T P + Q + P B (1/rho^2 - 2/r) B^T P = 0`` for P = P^T > 0.

    ``rho`` (the attenuation level of the H-infinity term) and ``r`` (the gain
    divisor of ``uh = E^T P B / r``, eq. 25) are > 0; ``Q`` symmetric positive
    definite. Branches on the sign of ``1/rho^2 - 2/r`` (module docstring). Raises
    ``ValueError`` when no symmetric positive definite solution exists or the
    residual exceeds 1e-8 relative to the terms of the equation.
    """
    A, B, Q, n = _as_inputs(A, B, Q, rho, r)
    c = 1.0 / rho**2 - 2.0 / r
    if abs(c) <= 8.0 * np.finfo(float).eps * (1.0 / rho**2):
        kind = "lyapunov"
        P = sla.solve_continuous_lyapunov(A.T, -Q)
    elif c < 0.0:
        kind = "riccati"
        try:
            P = sla.solve_continuous_are(A, B, Q, np.eye(B.shape[1]) / (-c))
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ValueError(
                f"solve_tracking_riccati: the CARE for rho = {rho:g}, r = {r:g} has no stabilising solution ({exc})"
            ) from None
    else:
        kind = "riccati"
        P = _stable_subspace_solution(A, B, Q, c, rho, r, n)
    asym = np.abs(P - P.T).max()
    if not np.all(np.isfinite(P)) or asym > 1e-8 * max(1.0, np.abs(P).max()):
        raise ValueError(
            f"solve_tracking_riccati: the solution for rho = {rho:g}, r = {r:g} is not symmetric "
            f"(max |P - P^T| = {asym:g})"
        )
    P = 0.5 * (P + P.T)
    eig = np.linalg.eigvalsh(P)
    if eig.min() <= 0.0:
        raise ValueError(
            f"solve_tracking_riccati: P for rho = {rho:g}, r = {r:g} is not positive definite "
            f"(eigenvalues {eig.tolist()}); is A Hurwitz?"
        )
    res = riccati_residual(P, A, B, Q, c)
    residual = float(np.abs(res).max())
    PB = P @ B
    terms = max(np.abs(Q).max(), np.abs(P @ A).max(), abs(c) * np.abs(PB @ PB.T).max())
    if residual > 1e-8 * terms:
        raise ValueError(f"solve_tracking_riccati: residual {residual:g} too large for rho = {rho:g}, r = {r:g}")
    return RiccatiSolution(P=P, residual=residual, kind=kind, eigenvalues=eig, coefficient=float(c))


def lyapunov_PB(k1, k2, q):
    """``P B`` (..., 2) of the Lyapunov form of eq. (26), ``A^T P + P A = -Q`` with
    ``A = [[0, 1], [-k2, -k1]]``, ``B = [0, 1]^T`` and ``Q = diag(q)``, in closed form and
    in JAX (traceable: a tuned ``k1``, ``k2`` or ``Q``; rlvsim.control.tunable). Written out,
    ``(1,1)``: ``-2 k2 p12 = -q1``; ``(2,2)``: ``2 (p12 - k1 p22) = -q2``; ``(1,2)``:
    ``p11 = k2 p22 + k1 p12``, so ``P B = (p12, p22) = (q1 / (2 k2), (p12 + q2 / 2) / k1)``.
    ``k1``, ``k2`` broadcast over the channels; tests check it against SciPy's
    ``solve_continuous_lyapunov`` (``solve_tracking_riccati``)."""
    import jax.numpy as jnp

    k1, k2, q = jnp.asarray(k1, dtype=float), jnp.asarray(k2, dtype=float), jnp.asarray(q, dtype=float)
    p12 = q[0] / (2.0 * k2)
    p22 = (p12 + 0.5 * q[1]) / k1
    return jnp.stack([p12, p22], axis=-1)


def _care_host(A, B, Q, R):
    return np.asarray(sla.solve_continuous_are(np.asarray(A), np.asarray(B), np.asarray(Q), np.asarray(R)))


def _lyapunov_kron(F, C):
    """``X`` with ``F^T X + X F = -C`` (n x n), by the Kronecker form ``(I (x) F^T + F^T (x)
    I) vec X = -vec C`` (JAX; n is 6 here: a 36 x 36 solve)."""
    import jax.numpy as jnp

    n = F.shape[0]
    eye = jnp.eye(n)
    M = jnp.kron(eye, F.T) + jnp.kron(F.T, eye)
    return jnp.linalg.solve(M, -C.T.reshape(-1)).reshape(n, n).T


def care(A, B, Q, R):
    """The stabilising solution ``P`` of the CARE ``A^T P + P A - P B R^-1 B^T P + Q = 0``,
    traceable and differentiable (JAX): the value is SciPy's ``solve_continuous_are``
    (a host callback), the derivative the implicit one. Differentiating the CARE, with the
    closed loop ``F = A - B K`` and ``K = R^-1 B^T P``,

        F^T dP + dP F = -( dQ + dA^T P + P dA - P dB K - K^T dB^T P + K^T dR K ),

    a Lyapunov equation in ``dP`` (``F`` is Hurwitz at the stabilising solution), solved in
    its Kronecker form. It is linear in the tangents, so JAX transposes it for reverse
    mode. tests/test_tune.py checks the value against python-control's ``lqr`` and the
    derivative against central differences."""
    import jax
    import jax.numpy as jnp

    @jax.custom_jvp
    def solve(A, B, Q, R):
        shape = jax.ShapeDtypeStruct(A.shape, A.dtype)
        return jax.pure_callback(_care_host, shape, A, B, Q, R, vmap_method="sequential")

    @solve.defjvp
    def _jvp(primals, tangents):
        A, B, Q, R = primals
        dA, dB, dQ, dR = tangents
        P = solve(A, B, Q, R)
        K = jnp.linalg.solve(R, B.T @ P)
        F = A - B @ K
        C = dQ + dA.T @ P + P @ dA - P @ dB @ K - K.T @ dB.T @ P + K.T @ dR @ K
        return P, _lyapunov_kron(F, C)

    f = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731
    return solve(f(A), f(B), f(Q), f(R))
