"""The seed's conventional damping matrix from modal parameters (its Eq. 13, Table 5).

What a test engineer uses instead of the DSM: assume the damping is proportional, so
that the real normal modes ``Ψ`` of ``(M, K)`` diagonalise it (Eq. 12), and put the
measured modal damping ratios back through them:

    C = Ψ⁻ᵀ diag(2 ξ_r Ω_r M_r) Ψ⁻¹,      M_r = ψ_rᵀ M ψ_r,            (Eq. 13)

with ``M`` and ``K`` from the real part of the dynamic stiffness,
``Real H⁻¹(ω) = K − ω²M`` (Eq. 14, the DSM regression), ``Ω_r`` the undamped natural
frequencies of ``(M, K)`` and ``ξ_r`` from a modal analysis. It is exact for a
proportionally damped structure and biased otherwise (the modes of ``(M, K)`` do not
diagonalise a non-proportional ``C``; its off-diagonal modal terms are dropped).

Conventions the paper leaves open, and the choices made here:

* Eq. 14's ``M`` and ``K`` are not symmetric (its Tables 3 and 4) but Table 5 is: the
  symmetric parts ``(A + Aᵀ)/2`` are used for the real normal modes.
* ``Ω_r`` "may be obtained either experimentally or analytically": here from ``(M, K)``
  as for Table 5 unless ``freqs_hz`` is given; rigid-body (or indefinite) modes get
  ``Ω_r = √max(Ω_r², 0)``, so any ratio given to them adds (almost) nothing (the seed
  gives them ``ξ = 0.01``, :data:`UNIDENTIFIED_ZETA`).
* The damping ratio of a pole ``λ`` is ``ξ = −Re λ / |λ|`` and it is paired with the
  mode of ``(M, K)`` nearest in frequency (``|λ|`` against ``Ω_r``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from .._validate import numeric_array
from ..dsm import dsm
from .decomposition import pole_residue

__all__ = ["UNIDENTIFIED_ZETA", "conventional_damping", "conventional_from_frf"]

#: Damping ratio the seed gives the modes a modal analysis does not identify (its two
#: rigid-body modes, Section 3.2.2.3).
UNIDENTIFIED_ZETA = 0.01


def conventional_damping(
    M: np.ndarray,
    K: np.ndarray,
    zeta: np.ndarray,
    *,
    freqs_hz: np.ndarray | None = None,
    shapes: np.ndarray | None = None,
) -> np.ndarray:
    """Proportional damping matrix of Eq. 13 from modal parameters.

    Parameters
    ----------
    M, K : ndarray, shape (n, n)
        Mass (kg) and stiffness (N/m), e.g. from Eq. 14 (symmetric parts are used).
    zeta : array_like, shape (n,)
        Modal damping ratios, one per mode in ascending order of frequency (or in the
        order of ``shapes``' columns).
    freqs_hz : array_like, shape (n,), optional
        Undamped natural frequencies ``Ω_r/2π`` (Hz) of the same modes; default: those
        of ``(M, K)``.
    shapes : ndarray, shape (n, n), optional
        Real mode shapes ``Ψ`` (columns, any scaling); default: the real normal modes
        of ``(M, K)``.

    Returns
    -------
    ndarray, shape (n, n)
        ``C`` (N s/m), symmetric.
    """
    M = _square(M, "M")
    K = _square(K, "K")
    n = M.shape[0]
    if K.shape != M.shape:
        raise ValueError(f"K must have the shape of M, {M.shape}; received {K.shape}")
    z = np.asarray(zeta, dtype=float)
    if z.shape != (n,) or not np.all(np.isfinite(z)):
        raise ValueError(f"zeta must hold {n} finite damping ratios; received shape {z.shape}")
    Ms, Ks = 0.5 * (M + M.T), 0.5 * (K + K.T)
    if shapes is None:
        lam, Psi = sla.eigh(Ks, Ms)
    else:
        Psi = np.asarray(shapes)
        if np.iscomplexobj(Psi) or Psi.shape != (n, n):
            raise ValueError(
                f"shapes must be a real ({n}, {n}) matrix of mode shapes; received "
                f"{Psi.dtype} of shape {Psi.shape}"
            )
        Psi = numeric_array(Psi, "shapes", ndim=2, real=True)
        lam = np.einsum("ir,ij,jr->r", Psi, Ks, Psi) / np.einsum("ir,ij,jr->r", Psi, Ms, Psi)
    if freqs_hz is None:
        Om = np.sqrt(np.clip(lam, 0.0, None))
    else:
        Om = 2 * np.pi * np.asarray(freqs_hz, dtype=float)
        if Om.shape != (n,) or not np.all(np.isfinite(Om)) or np.any(Om < 0):
            raise ValueError(f"freqs_hz must hold {n} finite frequencies >= 0; received {freqs_hz!r}")
    Mr = np.einsum("ir,ij,jr->r", Psi, Ms, Psi)
    Pi = np.linalg.inv(Psi)
    C = Pi.T @ ((2 * z * Om * Mr)[:, None] * Pi)
    return 0.5 * (C + C.T)


def _square(x: object, name: str) -> np.ndarray:
    a = numeric_array(x, name, ndim=2, real=True)
    if a.shape[0] != a.shape[1] or a.shape[0] == 0:
        raise ValueError(f"{name} must be a square (n, n) matrix; received shape {a.shape}")
    return a


def conventional_from_frf(
    H: np.ndarray,
    freqs: np.ndarray,
    *,
    kind: str = "receptance",
    poles: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. 13 from a measured square FRF matrix, as in the seed's Table 5.

    ``M`` and ``K`` come from the DSM regression (Eq. 14, :func:`bayesdsm.dsm`), the
    damping ratios from ``poles`` (a modal analysis) or, without them, from the poles
    with ``Im λ > 0`` of the DSM-identified ``(M, K, C)`` (the symmetric parts of the
    viscous regression; an overdamped mode of that fit has none and gets
    :data:`UNIDENTIFIED_ZETA`).

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Measured FRF matrix, convention ``exp(+jωt)``.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz.
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``.
    poles : array_like, shape (m,), complex, optional
        Identified poles ``λ_r`` (rad/s, ``Re λ < 0``), one per mode, ``m <= n``; each
        sets ``ξ = −Re λ/|λ|`` of the mode of ``(M, K)`` nearest in frequency. Modes
        left without a pole get :data:`UNIDENTIFIED_ZETA`.

    Returns
    -------
    ndarray, shape (n, n)
        ``C`` (N s/m), symmetric.
    """
    r = dsm(H, freqs, kind=kind, damping="viscous")
    M, K = 0.5 * (r.M + r.M.T), 0.5 * (r.K + r.K.T)
    n = M.shape[0]
    if poles is None:
        lam = pole_residue(M, K, 0.5 * (r.C + r.C.T)).poles
        lam = lam[lam.imag > 0]
    else:
        lam = np.asarray(poles, dtype=complex).ravel()
        if lam.size > n or lam.size == 0 or not np.all(np.isfinite(lam)) or np.any(lam == 0):
            raise ValueError(f"poles must hold 1 to {n} finite non-zero poles; received {poles!r}")
    Om = np.sqrt(np.clip(sla.eigh(K, M, eigvals_only=True), 0.0, None))
    cost = np.abs(np.log(np.maximum(Om[:, None], 1e-300) / np.abs(lam)[None, :]))
    rows, cols = linear_sum_assignment(cost)
    zeta = np.full(n, UNIDENTIFIED_ZETA)
    zeta[rows] = -lam[cols].real / np.abs(lam[cols])
    return conventional_damping(M, K, zeta)
