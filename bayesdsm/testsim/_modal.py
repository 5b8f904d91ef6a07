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

import numpy as np
import scipy.linalg as sla

from ..modal.decomposition import PoleResidue, pole_residue
from ..systems import System

#: Relative size below which an eigenvalue of K (in the mass metric) is a rigid-body mode.
RIGID_TOL = 1e-9
KIND_OF_OUTPUT = {"displacement": 0, "velocity": 1, "acceleration": 2}


#: The pole–residue form of a System (poles, left, right, residues, rigid, n_rigid).
Modal = PoleResidue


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
    """Pole–residue form of a viscous System (module docstring), poles by ``|λ|``."""
    viscous_only(system, "the pole-residue form")
    mod = pole_residue(system.M, system.K, system.C, rigid_tol=RIGID_TOL, max_cond=1e10)
    order = np.lexsort((mod.poles.imag, np.abs(mod.poles)))
    return Modal(mod.poles[order], mod.left[order], mod.right[order], mod.rigid, mod.n_rigid)
