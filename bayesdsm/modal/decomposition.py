"""The pole–residue form of ``(s²M + sC + K + jD)⁻¹``: one state-space decomposition.

Convention ``exp(+jωt)``, ``s = jω``: the receptance ``H(ω) = (K − ω²M + jωC + jD)⁻¹``
(m/N) is exactly

    H(ω) = P / s² + Σ_r R_r / (s − λ_r),      R_r = l_r r_rᵀ,

with the poles ``λ_r`` (rad/s) and rank-one residue matrices ``R_r`` (m/(N s)) of the
first-order form ``A = [[0, I], [−M⁻¹K', −M⁻¹C]]``, ``K' = K + jD``, ``A = V Λ V⁻¹``:
``l_r = V[:n, r]`` (the displacement part of the right eigenvector) and
``r_rᵀ = (V⁻¹B)[r]``, ``B = [0; M⁻¹]``. ``P`` is the projector ``Φ₀Φ₀ᵀ`` on the
mass-normalised undamped rigid-body modes (``KΦ₀ = CΦ₀ = DΦ₀ = 0``) when they are split
off (``rigid_tol``); the first-order form of the remaining elastic part is then taken in
the undamped elastic modal coordinates. Without the split a rigid-body mode is a double
pole at 0 with a (nearly) defective eigenvector pair: exact in exact arithmetic, with an
error ~``1e-16 · cond(V)`` in floating point.

For symmetric ``M, C, K, D`` the residues are symmetric (reciprocity). With ``D = 0``
the poles come in conjugate pairs and ``Σ_r R_r = 0`` (the displacement impulse
response ``Σ R_r e^{λ_r t}`` starts at 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["PoleResidue", "pole_residue"]


@dataclass(frozen=True, eq=False)
class PoleResidue:
    """Poles, rank-one residue factors and rigid-body projector of a receptance.

    Leading axes ``...`` are the batch axes of the matrices decomposed; ``m`` is the
    number of poles (``2n`` without rigid-body split, ``2(n − n_rigid)`` with it).

    Attributes
    ----------
    poles : ndarray, shape (..., m), complex
        ``λ_r`` in rad/s; ``Re λ_r < 0`` for a damped mode.
    left : ndarray, shape (..., m, n), complex
        ``l_r``: displacement part of each right eigenvector (the complex mode shape).
    right : ndarray, shape (..., m, n), complex
        ``r_r``: input part of each left eigenvector (scaled so that ``R_r = l_r r_rᵀ``).
    rigid : ndarray, shape (..., n, n), float
        ``P`` (1/kg), the undamped rigid-body part ``P/s²``; zero without the split
        (but for an exactly zero ``μ_r`` of the paired form, see ``paired``).
    n_rigid : int
        Number of rigid-body modes split off (the largest number in the batch).
    paired : bool
        True without viscous damping (``C`` omitted, no ``rigid_tol``): ``m = 2n``, poles
        are ``±jν_r``, ``ν_r = √μ_r`` (``μ_r`` the eigenvalues of ``M⁻¹(K + jD)``):
        ``poles[..., n:] = −poles[..., :n]``, ``left[..., n:, :] = left[..., :n, :]``,
        ``right[..., n:, :] = −right[..., :n, :]``, so that each pair sums to
        ``l_r (2λ_r r_r)ᵀ / (μ_r − ω²)`` with ``μ_r = −λ_r²`` (``r < n``).
    """

    poles: np.ndarray
    left: np.ndarray
    right: np.ndarray
    rigid: np.ndarray
    n_rigid: int
    paired: bool = False

    @cached_property
    def residues(self) -> np.ndarray:
        """``R_r = l_r r_rᵀ``, shape (..., m, n, n), complex (m/(N s))."""
        return self.left[..., :, None] * self.right[..., None, :]

    def direct(self, p: int) -> np.ndarray:
        """Constant (impulsive) term of ``s^p H(s)``: 0 for ``p < 2``, ``P + Σ R_r λ_r`` for 2.

        For ``p = 2`` it equals ``M⁻¹`` (the acceleration's instantaneous response).
        Shape (..., n, n), real.
        """
        if p < 2:
            return np.zeros(self.rigid.shape)
        return self.rigid + np.einsum("...r,...rij->...ij", self.poles, self.residues).real

    def frf(self, omega: np.ndarray, p: int = 0) -> np.ndarray:
        """``(jω)^p H(ω)`` from the pole form, shape (..., n_freq, n, n), complex.

        Parameters
        ----------
        omega : ndarray, shape (n_freq,)
            Circular frequencies (rad/s), non-zero where ``n_rigid > 0``.
        p : int
            Power of ``jω``: 0 receptance, 1 mobility, 2 accelerance.
        """
        s = 1j * np.asarray(omega, dtype=float)
        g = 1.0 / (s[:, None] - self.poles[..., None, :])  # (..., F, m)
        el = np.einsum("...kr,...rij->...kij", g, self.residues)
        if self.n_rigid:
            el = el + self.rigid[..., None, :, :] / (s**2)[:, None, None]
        return (s**p)[:, None, None] * el


def pole_residue(
    M: np.ndarray,
    K: np.ndarray,
    C: np.ndarray | None = None,
    D: np.ndarray | None = None,
    *,
    rigid_tol: float | None = None,
    max_cond: float | None = None,
) -> PoleResidue:
    """Pole–residue form of ``(s²M + sC + K + jD)⁻¹`` for a batch of systems.

    Parameters
    ----------
    M, K : ndarray, shape (..., n, n)
        Mass (kg, invertible) and stiffness (N/m) of each set; leading axes are a batch.
    C, D : ndarray, shape (..., n, n), optional
        Viscous (N s/m) and structural (N/m) damping; zero if omitted.
    rigid_tol : float, optional
        Split off the undamped rigid-body modes: the eigenvalues of ``(K, M)`` with
        ``|Ω²| <= rigid_tol · max|Ω²|`` (M, K must then be symmetric and M positive
        definite, and every set in the batch must have the same number of them).
        ``None``: no split (one state-space eigen-decomposition of each set, the fast
        path for many parameter sets).
    max_cond : float, optional
        Raise ``ValueError`` when the condition number of an eigenvector matrix exceeds
        it ((nearly) repeated defective poles, e.g. critical damping).

    Returns
    -------
    PoleResidue
        ``H(ω) = P/(jω)² + Σ_r R_r/(jω − λ_r)`` (module docstring).

    Raises
    ------
    numpy.linalg.LinAlgError
        Where ``M`` or an eigenvector matrix is exactly singular (without the split).
    ValueError
        For mismatched shapes, a damped rigid-body mode, a batch with different numbers
        of rigid-body modes, or ``cond(V) > max_cond``.
    """
    M, K = np.asarray(M), np.asarray(K)
    if M.ndim < 2 or M.shape[-1] != M.shape[-2] or K.shape != M.shape:
        raise ValueError(f"M and K must have one shape (..., n, n); received {M.shape} and {K.shape}")
    for name, X in (("C", C), ("D", D)):
        if X is not None and np.shape(X) != M.shape:
            raise ValueError(f"{name} must have the shape of M, {M.shape}; received {np.shape(X)}")
    if rigid_tol is None:
        out, V = _state_space(M, K, C, D)
    else:
        out, V = _split(M, K, C, D, rigid_tol)
    if max_cond is not None and V.shape[-1] and np.any(np.linalg.cond(V) > max_cond):
        raise ValueError("system has (nearly) repeated defective poles, e.g. critical damping")
    return out


def _state_space(M, K, C, D) -> tuple[PoleResidue, np.ndarray]:
    """The first-order form in physical coordinates (no rigid-body split)."""
    n = M.shape[-1]
    Kc = K if D is None else K + 1j * D
    Minv = np.linalg.inv(M)
    if C is None:
        return _pairs(Minv, Kc)
    A = np.zeros((*M.shape[:-2], 2 * n, 2 * n), dtype=np.result_type(Kc, C))
    A[..., :n, n:] = np.eye(n)
    A[..., n:, :n] = -Minv @ Kc
    A[..., n:, n:] = -Minv @ C
    lam, V = np.linalg.eig(A)  # (..., 2n), (..., 2n, 2n)
    B = np.zeros((*M.shape[:-2], 2 * n, n), dtype=V.dtype)
    B[..., n:, :] = Minv
    right = np.linalg.solve(V, B)  # (..., 2n, n): V⁻¹B
    left = np.swapaxes(V[..., :n, :], -1, -2)  # (..., 2n, n)
    return PoleResidue(lam, left, right, np.zeros(M.shape), 0), V


def _pairs(Minv, Kc) -> tuple[PoleResidue, np.ndarray]:
    """No viscous damping: ``M⁻¹K' = V μ V⁻¹`` (n × n), poles ``±j√μ_r`` in pairs.

    ``V[:, r] (V⁻¹M⁻¹)[r] / (μ_r − ω²)`` is split into the two poles ``±jν_r``,
    ``ν_r = √μ_r``, with residues ``±V[:, r] (V⁻¹M⁻¹)[r] / (2jν_r)``; an exactly zero
    ``μ_r`` is a rigid-body mode and goes to ``P`` (its pair keeps zero residues).
    """
    mu, V = np.linalg.eig(Minv @ Kc)  # (..., n), (..., n, n)
    psi = np.linalg.solve(V, Minv.astype(V.dtype))  # (..., n, n): V⁻¹M⁻¹
    zero = mu == 0
    nu = np.sqrt(mu)
    scale = np.where(zero, 0.0, 0.5 / np.where(zero, 1.0, 1j * nu))
    half = psi * scale[..., :, None]
    lam = np.concatenate([1j * nu, -1j * nu], axis=-1)
    left = np.concatenate([np.swapaxes(V, -1, -2)] * 2, axis=-2)
    right = np.concatenate([half, -half], axis=-2)
    n0 = int(zero.sum(axis=-1).max()) if zero.size else 0
    P = np.zeros(Minv.shape)
    if n0:
        P = np.einsum("...ir,...rj->...ij", V * zero[..., None, :], psi).real
    return PoleResidue(lam, left, right, P, n0, paired=True), V


def _split(M, K, C, D, tol) -> tuple[PoleResidue, np.ndarray]:
    """Rigid-body modes split off; the elastic part in undamped modal coordinates."""
    n = M.shape[-1]
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError as exc:
        raise ValueError("M must be symmetric positive definite to split rigid-body modes") from exc
    Li = np.linalg.inv(L)
    Kt = Li @ K @ np.swapaxes(Li, -1, -2)
    lam, U = np.linalg.eigh(0.5 * (Kt + np.swapaxes(Kt, -1, -2)))
    Phi = np.swapaxes(Li, -1, -2) @ U  # mass-normalised undamped modes
    scale = np.maximum(np.abs(lam).max(axis=-1, keepdims=True), 1e-300)
    is_rb = np.abs(lam) <= tol * scale
    counts = np.unique(is_rb.sum(axis=-1))
    if counts.size > 1:
        raise ValueError(f"every set must have one number of rigid-body modes; received {counts}")
    n0 = int(counts[0]) if counts.size else 0
    order = np.argsort(~is_rb, axis=-1, kind="stable")  # rigid first, then ascending
    lam = np.take_along_axis(lam, order, axis=-1)
    Phi = np.take_along_axis(Phi, order[..., None, :], axis=-1)
    rb, el = Phi[..., :n0], Phi[..., n0:]
    for name, X in (("C", C), ("D", D)):
        if X is not None and n0:
            nx = np.maximum(np.linalg.norm(X, axis=(-2, -1)), 1e-300)
            if np.any(np.linalg.norm(X @ rb, axis=(-2, -1)) > 1e-9 * nx):
                raise ValueError(
                    f"system has a rigid-body mode that {name} damps; only undamped "
                    "rigid-body modes (K φ = C φ = D φ = 0) are supported"
                )
    P = rb @ np.swapaxes(rb, -1, -2)
    me = n - n0
    elT = np.swapaxes(el, -1, -2)
    Ke = lam[..., n0:, None] * np.eye(me)
    if D is not None:
        Ke = Ke + 1j * (elT @ D @ el)
    A = np.zeros((*M.shape[:-2], 2 * me, 2 * me), dtype=Ke.dtype)
    A[..., :me, me:] = np.eye(me)
    A[..., me:, :me] = -Ke
    if C is not None:
        A[..., me:, me:] = -(elT @ C @ el)
    poles, V = np.linalg.eig(A)
    B = np.zeros((*M.shape[:-2], 2 * me, me), dtype=V.dtype)
    B[..., me:, :] = np.eye(me)
    right = np.linalg.solve(V, B) @ elT  # (..., 2me, n)
    left = np.swapaxes(el @ V[..., :me, :], -1, -2)  # (..., 2me, n)
    return PoleResidue(poles, left, right, P, n0), V
