"""Pole–residue form of a viscously damped System, with rigid-body modes split off.

For ``M ẍ + C ẋ + K x = f`` with undamped rigid-body modes ``Φ₀`` (``KΦ₀ = CΦ₀ = 0``,
mass-normalised), the receptance is exactly

    H(s) = P / s² + Σ_r R_r / (s − λ_r),      P = Φ₀ Φ₀ᵀ,  s = jω,

where ``λ_r`` are the ``2(n − n₀)`` poles of the elastic part (first-order form in
the elastic undamped modal coordinates) and ``R_r`` their residue matrices. The
elastic displacement impulse response ``Σ R_r e^{λ_r t}`` starts at 0, so ``Σ R_r = 0``.
Derivatives: the kind with power ``p`` of ``s`` has residues ``R_r λ_r^p`` and a direct
(impulsive) term ``Σ_{q<p} R_r λ_r^{p−1−q} s^q``, which for ``p = 2`` is the constant
``D₂ = P + Σ R_r λ_r`` (it equals ``M⁻¹``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..systems import System

#: Relative size below which an eigenvalue of K (in the mass metric) is a rigid-body mode.
RIGID_TOL = 1e-9
KIND_OF_OUTPUT = {"displacement": 0, "velocity": 1, "acceleration": 2}


@dataclass(frozen=True, eq=False)
class Modal:
    """Poles (rad/s), receptance residues (m/N/s) and rigid-body projector (1/kg)."""

    poles: np.ndarray  # (m,) complex
    residues: np.ndarray  # (m, n, n) complex, R_r = outer(left_r, right_r)
    rigid: np.ndarray  # (n, n) real
    n_rigid: int
    left: np.ndarray  # (m, n) complex
    right: np.ndarray  # (m, n) complex

    def direct(self, p: int) -> np.ndarray:
        """Constant (impulsive) term of the kind of power ``p``: 0, 0, ``P + Σ R λ``."""
        if p < 2:
            return np.zeros(self.rigid.shape)
        return self.rigid + np.einsum("r,rij->ij", self.poles, self.residues).real

    def frf(self, omega: np.ndarray, p: int) -> np.ndarray:
        """Continuous-time FRF ``(jω)^p H(jω)`` of shape (n_freq, n, n) from the pole form."""
        s = 1j * np.asarray(omega, dtype=float)
        el = np.einsum("kr,rij->kij", 1.0 / (s[:, None] - self.poles[None, :]), self.residues)
        return (s**p)[:, None, None] * (self.rigid[None] / (s**2)[:, None, None] + el)


def viscous_only(system: System, what: str) -> None:
    """Raise unless ``system`` has a causal time-domain model (viscous damping only)."""
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    if np.any(system.D != 0) or system.L_extra is not None:
        raise ValueError(
            f"{what} needs a viscously damped System (D = 0 and no L_extra): structural or "
            "frequency-dependent damping has no causal time-domain model; received "
            f"{system.name!r} with {'D != 0' if np.any(system.D != 0) else 'L_extra'}"
        )


def rigid_modes(system: System) -> np.ndarray:
    """Mass-normalised rigid-body modes (n, n₀) of ``K``; raise if they are damped."""
    lam, phi = sla.eigh(system.K, system.M)
    scale = max(np.abs(lam).max(), 1e-300)
    rb = phi[:, np.abs(lam) <= RIGID_TOL * scale]
    for key in ("C", "D"):
        X = getattr(system, key)
        if rb.shape[1] and np.linalg.norm(X @ rb) > 1e-9 * max(np.linalg.norm(X), 1e-300):
            raise ValueError(
                f"system has a rigid-body mode that {key} damps; only undamped rigid-body "
                "modes (K φ = C φ = D φ = 0) are supported"
            )
    return rb


def modal(system: System) -> Modal:
    """Pole–residue form of a viscous System (see the module docstring)."""
    viscous_only(system, "the pole-residue form")
    lam, phi = sla.eigh(system.K, system.M)
    scale = max(np.abs(lam).max(), 1e-300)
    is_rb = np.abs(lam) <= RIGID_TOL * scale
    rb = rigid_modes(system)
    el = phi[:, ~is_rb]
    me = el.shape[1]
    P = rb @ rb.T
    if me == 0:
        z = np.zeros((0, system.n), complex)
        return Modal(
            np.zeros(0, complex), np.zeros((0, system.n, system.n), complex), P, rb.shape[1], z, z
        )
    Ce = el.T @ system.C @ el
    A = np.block([[np.zeros((me, me)), np.eye(me)], [-np.diag(lam[~is_rb]), -Ce]])
    poles, V = np.linalg.eig(A)
    if np.linalg.cond(V) > 1e10:
        raise ValueError("system has (nearly) repeated defective poles, e.g. critical damping")
    W = np.linalg.inv(V)
    left = el @ V[:me, :]  # (n, 2me): displacement part of each right eigenvector
    right = W[:, me:] @ el.T  # (2me, n): input part of each left eigenvector
    R = np.einsum("ir,rj->rij", left, right)
    order = np.lexsort((poles.imag, np.abs(poles)))
    return Modal(poles[order], R[order], P, rb.shape[1], left.T[order], right[order])
