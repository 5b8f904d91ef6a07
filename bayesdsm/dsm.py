"""The seed's deterministic pipeline: invert H, split the DSM, regress C, K, M.

Ozgen & Kim: Eq. 2 ``S = H⁻¹``; Eq. 3 ``L = Imag S``, ``Real S = K − ω²M``; Eq. 4 the
per-element linear regression ``L(ω) ≈ ωC``; Eq. 14 ``Real S ≈ K − ω²M``. The stacked
pseudo-inverses of Eqs. 4 and 14 act element by element, so they are computed as one
least-squares problem per element over the frequency lines.
"""

from __future__ import annotations

import numpy as np

from . import _validate as v
from ._linalg import inv, lstsq_basis
from ._prepare import damping_count, prepare
from .model.damping import get as get_damping
from .types import DAMPING_MODELS, DSMResult, basis

__all__ = ["dsm"]


def dsm(
    H: np.ndarray,
    freqs: np.ndarray,
    *,
    kind: str = "receptance",
    damping: str = "viscous",
    order: int | None = None,
) -> DSMResult:
    """Identify the damping (and K, M) from a square FRF matrix by DSM regression.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Measured FRF matrix; ``H[k, i, j]`` is the response at dof ``i`` to a unit force
        at dof ``j`` on line ``k``. Convention ``exp(+jωt)``: a conjugated FRF flips the
        sign of the identified damping (see :func:`bayesdsm.diagnose`).
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz, strictly increasing, > 0.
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
        Matrices are not symmetrised (as in the seed's Eq. 4).

    Raises
    ------
    ValueError
        For a malformed or singular ``H``, a bad frequency grid, an unknown option, or
        fewer lines than :func:`bayesdsm._prepare.min_lines` (the damping coefficients
        per element + 2).
    """
    v.choice("damping", damping, DAMPING_MODELS)
    p = v.order(order, damping == "poly")
    m = prepare(H, freqs, kind=kind, n_damping=damping_count(damping, p))
    return fit_stiffness(inv(m.receptance), m.freqs, damping, p)


def fit_stiffness(S: np.ndarray, f: np.ndarray, damping: str, order: int | None) -> DSMResult:
    """Regressions of Eqs. 4 and 14 on a validated dynamic stiffness ``S`` (n_freq, n, n).

    What :func:`dsm` does after its input checks; for callers that hold a prepared
    measurement already (``identify``), so the checks and the inversion run once.
    """
    parts = fit_arrays(S, v.omega(f), damping, order)
    return DSMResult(freqs=f, S=S, **parts)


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
