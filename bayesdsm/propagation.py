"""First-order propagation of FRF noise through the inversion ``S = H⁻¹``.

One perturbation rule, ``δS = −S δH S``, for circular complex noise ``δH_ab`` that is
independent between elements with variances ``var_ab = E|δH_ab|²`` (real and imaginary
parts each ``var_ab/2``). For any fixed complex weights ``c``,
``Var(Imag Σ_ab c_ab δH_ab) = ½ Σ_ab |c_ab|² var_ab``; the functions below are this
identity for the elements of ``L = Imag S`` (:func:`dsm_var`) and of its symmetric part
(:func:`dsm_sym_var`, :func:`dsm_data`). Used by :func:`bayesdsm.diagnose`,
:func:`bayesdsm.advise_dofs` and the DSM-domain likelihood of :func:`bayesdsm.identify`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["dsm_var", "dsm_var_total", "dsm_std", "dsm_sym_var", "dsm_data"]


def dsm_var(S: np.ndarray, var: np.ndarray) -> np.ndarray:
    """First-order variance of each element of ``L = Imag H⁻¹``.

    Parameters
    ----------
    S : ndarray, shape (..., n, n), complex
        Dynamic stiffness ``H⁻¹`` (N/m for a receptance in m/N).
    var : ndarray, shape (..., n, n)
        Variances ``σ_ab²`` of the elements of ``H`` ((m/N)²).

    Returns
    -------
    ndarray, shape (..., n, n)
        ``var δL_ij = ½ Σ_ab |S_ia|² σ_ab² |S_bj|² = ½ (|S|∘² σ∘² |S|∘²)_ij``.
    """
    A = S.real**2 + S.imag**2
    return 0.5 * (A @ var @ A)


def dsm_var_total(S: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``Σ_ij`` of :func:`dsm_var` without forming it, shape (...).

    ``Σ_ij (A σ² A)_ij = Σ_ab (Σ_i A_ia) σ_ab² (Σ_j A_bj)`` with ``A = |S|∘²``: O(n²)
    per matrix instead of two matrix products.
    """
    A = S.real**2 + S.imag**2
    return 0.5 * np.einsum("...a,...ab,...b->...", A.sum(axis=-2), var, A.sum(axis=-1))


def dsm_std(S: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """First-order standard deviation of ``L = Imag H⁻¹``: ``√`` of :func:`dsm_var`.

    ``sigma`` holds the complex standard deviations ``σ_ab`` (same shape as ``S``).
    """
    return np.sqrt(dsm_var(S, sigma**2))


def dsm_sym_var(S: np.ndarray, var: np.ndarray) -> np.ndarray:
    """First-order variance of the symmetric part ``Imag ½(S + Sᵀ)``, shape (..., n, n).

    ``½(δS_ij + δS_ji) = −Σ_ab d_ab δH_ab`` with ``d_ab = ½(S_ia S_bj + S_ja S_bi)``, so
    the variance is ``½ Σ_ab |d_ab|² σ_ab²``. Expanding ``|d_ab|²`` gives
    ``⅛ [(AσA)_ij + (AσA)_ji + 2 Re X_ij]`` with ``A = |S|∘²`` and the cross term
    ``X_ij = Σ_ab S_ia S̄_ja σ_ab² S_bj S̄_bi``; on the diagonal it equals :func:`dsm_var`.
    """
    direct = dsm_var(S, var)
    Sc = S.conj()
    cross = np.einsum("...ia,...ja,...ab,...bj,...bi->...ij", S, Sc, var, S, Sc, optimize=True)
    return 0.25 * (direct + np.swapaxes(direct, -1, -2)) + 0.25 * cross.real


def dsm_data(H: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper triangle of the symmetrised ``Imag H⁻¹`` and its first-order variance.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Receptance (non-singular on every line).
    sigma : ndarray, shape (n_freq, n, n)
        Complex standard deviation of each element of ``H``.

    Returns
    -------
    y, var : ndarray, shape (n_freq, n(n+1)/2)
        ``Imag ½(S + Sᵀ)`` at the upper-triangle indices (``numpy.triu_indices``) and
        :func:`dsm_sym_var` there.
    """
    S = np.linalg.inv(H)
    iu = np.triu_indices(H.shape[-1])
    L = 0.5 * (S + np.swapaxes(S, -1, -2)).imag
    return L[:, iu[0], iu[1]], dsm_sym_var(S, sigma**2)[:, iu[0], iu[1]]
