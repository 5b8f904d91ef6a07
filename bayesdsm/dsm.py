"""The seed's deterministic pipeline: invert H, split the DSM, regress C, K, M.

Ozgen & Kim: Eq. 2 ``S = H⁻¹``; Eq. 3 ``L = Imag S``, ``Real S = K − ω²M``; Eq. 4 the
per-element linear regression ``L(ω) ≈ ωC``; Eq. 14 ``Real S ≈ K − ω²M``. The stacked
pseudo-inverses of Eqs. 4 and 14 act element by element, so they are computed as one
least-squares problem per element over the frequency lines.
"""

from __future__ import annotations

import numpy as np

from . import _validate as v
from ._linalg import inv, ldexp, lstsq_basis
from ._prepare import Measurement, damping_count, prepare
from .model.damping import get as get_damping
from .types import DAMPING_MODELS, DSMResult, basis

__all__ = ["dsm"]


def dsm(
    H: np.ndarray,
    freqs: np.ndarray | None = None,
    *,
    kind: str = "receptance",
    damping: str = "viscous",
    order: int | None = None,
) -> DSMResult:
    """Identify the damping (and K, M) from a square FRF matrix by DSM regression.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex, or FRFData
        Measured FRF matrix; ``H[k, i, j]`` is the response at dof ``i`` to a unit force
        at dof ``j`` on line ``k``. Convention ``exp(+jωt)``: a conjugated FRF flips the
        sign of the identified damping (a :class:`~bayesdsm.ConventionWarning` says so,
        see :mod:`bayesdsm._convention`). An :class:`bayesdsm.io.FRFData` gives
        ``freqs`` and ``kind`` too; it must have the same points as rows and columns.
    freqs : ndarray, shape (n_freq,), optional
        Frequencies in Hz, strictly increasing, > 0 (omit with an ``FRFData``).
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``: m/N, (m/s)/N or (m/s²)/N. Converted to receptance by ``(jω)^-p``.
    damping : {"viscous", "structural", "viscous+structural", "poly"}
        Model of ``L(ω) = Imag H⁻¹``: ``ωC``, ``D``, ``ωC + D``, or
        ``Σ_{p=0}^{order} A_p ω^p`` (ω in rad/s).
    order : int, optional
        Polynomial order, required for (and only for) ``damping="poly"``.

    Returns
    -------
    DSMResult
        ``S``, ``L``, the damping matrices, ``K``, ``M`` and the coefficient covariance.
        Matrices are not symmetrised (as in the seed's Eq. 4). Computed on the
        power-of-two normalised ``H`` and ``ω`` and scaled back exactly, so ``aH`` gives
        ``S/a, K/a, M/a, C/a`` and ``b·freqs`` gives ``C/b, M/b²`` to rounding.

    Warns
    -----
    ConventionWarning
        When ``H`` looks conjugated or of another kind than ``kind``.

    Raises
    ------
    ValueError
        For a malformed or singular ``H``, a bad frequency grid, an unknown option, or
        fewer lines than :func:`bayesdsm._prepare.min_lines` (the damping coefficients
        per element + 2), or a scale of ``H`` or ``freqs`` whose results cannot be
        represented in floating point.
    """
    v.choice("damping", damping, DAMPING_MODELS)
    p = v.order(order, damping == "poly")
    m = prepare(H, freqs, kind=kind, n_damping=damping_count(damping, p))
    return _fit_scaled(m, damping, p)


def fit_stiffness(S: np.ndarray, f: np.ndarray, damping: str, order: int | None) -> DSMResult:
    """Regressions of Eqs. 4 and 14 on a validated dynamic stiffness ``S`` (n_freq, n, n).

    What :func:`dsm` does after its input checks; for callers that hold a prepared
    measurement already (``identify``), so the checks and the inversion run once.
    """
    parts = fit_arrays(S, v.omega(f), damping, order)
    return DSMResult(freqs=f, S=S, **parts)


def _fit_scaled(m: Measurement, damping: str, order: int | None) -> DSMResult:
    """Eqs. 2, 4 and 14 on the power-of-two normalised receptance, scaled back exactly.

    With ``Ĥ = 2^−e H`` and ``ω̂ = 2^−g ω`` (:meth:`Measurement.scaled`), ``Ŝ = 2^e S``
    and the regressions on ``ω̂`` give ``K̂ = 2^e K``, ``M̂ = 2^(e+2g) M`` and, for the
    damping basis function ``ω^q``, coefficients ``2^(e+qg)`` times the true ones. The
    scalings are exact in floating point, so the result does not depend on the units
    of ``H`` or ``freqs`` (to rounding), and a result that cannot be represented is
    refused instead of returned as ``inf``, 0 or NaN.
    """
    Hn, wn = m.scaled()
    e, g = m.h_exp, m.f_exp
    Sn = inv(Hn)
    parts = fit_arrays(Sn, wn, damping, order)
    q = _basis_powers(damping, order)
    shift = {"K": -e, "M": -e - 2 * g, "L": -e}
    out: dict[str, object] = {"damping": damping}
    for key, val in parts.items():
        if key == "damping" or val is None:
            out[key] = val
        elif key == "coef_cov":
            s_ = -e - g * q
            out[key] = ldexp(ldexp(val, s_[:, None]), s_[None, :])
        elif key in shift:
            out[key] = ldexp(val, shift[key])
        elif key == "coef":
            out[key] = ldexp(val, (-e - g * q)[:, None, None])
        else:  # C: the basis ω (q = 1); D: the constant (q = 0)
            out[key] = ldexp(val, -e - g if key == "C" else -e)
    S = ldexp(Sn, -e)
    for key, val in (("S", S), *out.items()):
        if isinstance(val, np.ndarray) and not np.all(np.isfinite(val)):
            raise ValueError(
                f"H and freqs give a {key} that is not representable in floating point "
                f"(H up to 2^{e}, ω up to 2^{g}); rescale H or freqs"
            )
    return DSMResult(freqs=m.freqs, S=S, **out)


def _basis_powers(damping: str, order: int | None) -> np.ndarray:
    """Power ``q`` of ω of each damping basis function (``ωC``: 1, ``D``: 0, poly: 0..order)."""
    powers = {"C": np.array([1]), "D": np.array([0])}
    names = get_damping(damping).names
    return np.concatenate([np.arange(order + 1) if b == "L_coef" else powers[b] for b in names])


def fit_arrays(
    S: np.ndarray, w: np.ndarray, damping: str, order: int | None
) -> dict[str, np.ndarray | None | str]:
    """Vectorised regressions on ``S`` of shape (..., n_freq, n, n), leading axes batched.

    Returns the fields of :class:`DSMResult` except ``freqs`` and ``S``; every matrix has
    the leading axes of ``S``.
    """
    n = S.shape[-1]
    lead = S.shape[:-3]
    L = S.imag
    Y = L.reshape(*lead, w.size, n * n)
    B, XtX_inv, resid = lstsq_basis(basis(w, damping, order), Y)
    B = B.reshape(*lead, -1, n, n)
    dof = max(w.size - B.shape[-3], 1)
    s2 = np.sum(resid**2, axis=-2).reshape(*lead, n, n) / dof
    coef_cov = s2[..., None, None] * XtX_inv
    KM, _, _ = lstsq_basis(
        np.stack([np.ones_like(w), -(w**2)], axis=1), S.real.reshape(*lead, w.size, n * n)
    )
    KM = KM.reshape(*lead, 2, n, n)
    out: dict[str, np.ndarray | None | str] = {
        "L": L,
        "C": None,
        "D": None,
        "coef": None,
        "K": KM[..., 0, :, :],
        "M": KM[..., 1, :, :],
        "damping": damping,
        "coef_cov": coef_cov,
    }
    out.update(get_damping(damping).from_coefficients(B))
    return out
