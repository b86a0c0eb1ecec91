"""Draws of a DAVE-ML model's own uncertainty, for ``model.evaluate(..., perturbations=)``.

A model's ``uncertainties`` (varID -> ``Uncertainty``, from the file's ``<uncertainty>``
elements) say how far each uncertain value may lie from nominal. A draw is one
*standard variate* per uncertain variable:

* ``normalPDF``: a standard normal number z; the deviation is z b / numSigmas (b the
  bound). The normal variates are correlated as the file's ``correlation`` elements say:
  z = L e, e independent standard normals, L L^T = ``model.correlation`` (a Cholesky
  factor; the symmetric square root where the matrix is only semi-definite, as with a
  coefficient of +/-1);
* ``uniformPDF``: a number u in [0, 1); the deviation is (2u - 1) b for one bound b, or
  lower + u (upper - lower) for two.

``model.evaluate`` turns the variates into values (the effect: additive, multiplicative,
percentage, absolute), traced like the inputs, so a batch of draws is one ``vmap``::

    draws = sample(model, np.random.default_rng(7), 1000)       # varID -> (1000,)
    out = jax.vmap(lambda p: model.evaluate(inputs, perturbations=p))(draws)

``variates(model, u)`` makes the same draws from independent uniforms (one column per
uncertain variable, ``model.uncertainties`` order) by the inverse normal CDF, which is
how a campaign's per-run uniform stream (``rlvsim.campaign.draws``) would feed them.
"""

from __future__ import annotations

import numpy as np

from rlvsim.config import InputError
from rlvsim.vehicle.daveml.model import DavemlModel

_TINY = 2.0**-54  # keeps the inverse normal CDF finite at u = 0


def correlation_factor(model: DavemlModel) -> np.ndarray:
    """L with L L^T = ``model.correlation`` (rows and columns ``model.correlated``)."""
    c = np.asarray(model.correlation, dtype=float)
    if c.size == 0:
        return c
    try:
        return np.linalg.cholesky(c)
    except np.linalg.LinAlgError:  # semi-definite (|corrCoef| = 1): the symmetric square root
        w, v = np.linalg.eigh(c)
        return v * np.sqrt(np.clip(w, 0.0, None))


def variates(model: DavemlModel, u) -> dict[str, np.ndarray]:
    """Standard variates (varID -> array of shape ``u.shape[:-1]``) from independent
    uniforms ``u`` in [0, 1), last axis one column per ``model.uncertainties`` entry."""
    names = tuple(model.uncertainties)
    u = np.asarray(u, dtype=float)
    if u.ndim == 0 or u.shape[-1] != len(names):
        raise InputError(
            f"{model.file}: {u.shape[-1] if u.ndim else 0} uniform column(s) for "
            f"{len(names)} uncertain variable(s) ({', '.join(names) or 'none'})"
        )
    if np.any((u < 0.0) | (u > 1.0)):
        raise InputError(f"{model.file}: uniforms must lie in [0, 1]")
    out = {k: u[..., j] for j, k in enumerate(names) if model.uncertainties[k].pdf == "uniform"}
    if model.correlated:
        from scipy.special import ndtri  # imported here: scipy.special takes 0.2 s, and no run needs it

        cols = [names.index(k) for k in model.correlated]
        e = ndtri(np.clip(u[..., cols], _TINY, 1.0 - _TINY))
        z = e @ correlation_factor(model).T
        out.update({k: z[..., j] for j, k in enumerate(model.correlated)})
    return {k: out[k] for k in names}


def sample(model: DavemlModel, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """``n`` draws of the model's uncertainty (varID -> (n,) standard variates) from the
    NumPy generator ``rng``."""
    if not isinstance(rng, np.random.Generator):
        raise InputError(
            f"rng: {type(rng).__name__} is not a numpy.random.Generator; allowed: numpy.random.default_rng(seed)"
        )
    if int(n) != n or n < 0:
        raise InputError(f"n: {n!r} is not a count of draws")
    return variates(model, rng.random((int(n), len(model.uncertainties))))
