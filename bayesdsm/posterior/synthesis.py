"""Batched FRF synthesis: receptance of many parameter sets on many lines at once.

For the viscous, structural and viscous+structural models the receptance is built from
one eigen-decomposition per parameter set (a modal sum vectorised over the lines): the
pole–residue form ``H(jω) = Σ_r R_r / (jω − λ_r)`` of
:func:`bayesdsm.modal.pole_residue` (first-order form of ``M s² + C s + K + jD``).
These are algebraic identities, exact at every line. The frequency-dependent ``poly``
model uses one batched ``numpy.linalg.solve`` over (sets × lines).
"""

from __future__ import annotations

import numpy as np

from ..modal.decomposition import pole_residue

__all__ = ["receptance", "receptance_direct"]


def receptance(
    w: np.ndarray,
    K: np.ndarray,
    M: np.ndarray,
    C: np.ndarray | None = None,
    D: np.ndarray | None = None,
    L_coef: np.ndarray | None = None,
    *,
    tri: bool = False,
) -> np.ndarray:
    """Receptance of a batch of systems.

    Parameters
    ----------
    w : ndarray, shape (n_freq,)
        Circular frequencies (rad/s).
    K, M : ndarray, shape (W, n, n)
        Stiffness and (positive definite) mass of each of ``W`` parameter sets.
    C, D : ndarray, shape (W, n, n), optional
        Viscous (N s/m) and structural (N/m) damping.
    L_coef : ndarray, shape (W, P, n, n), optional
        Coefficients of ``L(ω) = Σ_p L_coef[p] ω^p`` (poly model; excludes C and D).
    tri : bool
        Return only the upper triangle (``numpy.triu_indices`` order): the receptance of
        symmetric matrices is symmetric.

    Returns
    -------
    ndarray, shape (W, n_freq, n, n) or (W, n_freq, n(n+1)/2), complex
        ``H = (K − ω²M + jL(ω))⁻¹``.
    """
    if L_coef is not None:
        H = receptance_direct(w, K, M, L_coef=L_coef)
        if tri:
            iu = np.triu_indices(K.shape[-1])
            return H[:, :, iu[0], iu[1]]
        return H
    try:
        return _modal(w, K, M, C, D, tri)
    except np.linalg.LinAlgError:  # defective eigenvectors: fall back to the solve
        H = receptance_direct(w, K, M, C=C, D=D)
        if tri:
            iu = np.triu_indices(K.shape[-1])
            return H[:, :, iu[0], iu[1]]
        return H


def _modal(w, K, M, C, D, tri):
    """Modal synthesis (see the module docstring)."""
    W, n = K.shape[0], K.shape[-1]
    pr = pole_residue(M, K, C, D)
    lam, lt, right = pr.poles, pr.left, pr.right  # (W, 2n), (W, 2n, n), (W, 2n, n)
    if pr.paired:  # no C: each pair ±jν_r sums to l_r (2λ_r r_r)ᵀ / (μ_r − ω²), μ = −λ²
        if pr.n_rigid:  # an exactly singular K + jD: the direct solve takes it
            raise np.linalg.LinAlgError("rigid-body mode without viscous damping")
        lam, lt = lam[:, :n], lt[:, :n]
        right = 2 * lam[:, :, None] * right[:, :n]
        g = 1.0 / (-(lam**2)[:, None, :] - (w**2)[None, :, None])  # (W, F, n)
    else:
        # g = 1/(jω − λ), written out in real arithmetic (complex division is slow).
        re = np.broadcast_to(-lam.real[:, None, :], (W, w.size, 2 * n))
        im = w[None, :, None] - lam.imag[:, None, :]
        den = re**2 + im**2
        g = np.empty((W, w.size, 2 * n), dtype=complex)
        g.real = re / den
        g.imag = -im / den
    # Residue matrices R_r = left[:, r] ⊗ right[r, :]: (W, modes, n, n), flattened.
    if tri:
        iu = np.triu_indices(n)
        R = lt[:, :, iu[0]] * right[:, :, iu[1]]  # (W, modes, T)
        return np.matmul(g, R)
    R = (lt[:, :, :, None] * right[:, :, None, :]).reshape(W, -1, n * n)
    return np.matmul(g, R).reshape(W, w.size, n, n)


def receptance_direct(
    w: np.ndarray,
    K: np.ndarray,
    M: np.ndarray,
    C: np.ndarray | None = None,
    D: np.ndarray | None = None,
    L_coef: np.ndarray | None = None,
) -> np.ndarray:
    """Receptance by one batched linear solve over (sets × lines); same signature."""
    n = K.shape[-1]
    S = K[:, None] - (w**2)[None, :, None, None] * M[:, None]
    L = np.zeros_like(S)
    if C is not None:
        L = L + w[None, :, None, None] * C[:, None]
    if D is not None:
        L = L + D[:, None]
    if L_coef is not None:
        powers = w[:, None] ** np.arange(L_coef.shape[1])[None, :]  # (F, P)
        L = L + np.einsum("kp,wpij->wkij", powers, L_coef)
    S = S + 1j * L
    eye = np.broadcast_to(np.eye(n, dtype=complex), S.shape)
    return np.linalg.solve(S, eye)
