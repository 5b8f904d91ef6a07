"""Forward models: lumped chains, damping models and FRF synthesis (NumPy only).

Convention: time dependence ``exp(+jωt)``; the dynamic stiffness is

    S(ω) = K − ω² M + j L(ω),   L(ω) = ω C + D + L_extra(ω),

and the receptance is ``H(ω) = S(ω)⁻¹`` (m/N). Mobility is ``jω H`` ((m/s)/N) and
accelerance ``−ω² H`` ((m/s²)/N). Frequencies are in Hz, ``ω = 2π f`` in rad/s.
All functions are pure and vectorised over frequency (first axis).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from . import _validate as v
from ._linalg import inv

__all__ = [
    "System",
    "chain",
    "modal_damping",
    "proportional_damping",
    "seed_4dof",
    "seed_6dof",
    "random_system",
]


@dataclass(frozen=True, eq=False)
class System:
    """A linear structure ``M ẍ + C ẋ + (K + jD) x + (frequency-dependent loss) = f``.

    Parameters
    ----------
    M, K : ndarray, shape (n, n)
        Mass (kg) and stiffness (N/m) matrices, symmetric.
    C : ndarray, shape (n, n), optional
        Viscous damping matrix (N s/m). Zero if omitted.
    D : ndarray, shape (n, n), optional
        Structural (hysteretic) damping matrix (N/m). Zero if omitted.
    L_extra : callable, optional
        ``L_extra(omega) -> (n_freq, n, n)`` real, an additional frequency-dependent part
        of ``L(ω)`` (for example a fractional-derivative or poly loss).
    name : str
        Label used in reports.
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray | None = None
    D: np.ndarray | None = None
    L_extra: Callable[[np.ndarray], np.ndarray] | None = None
    name: str = "system"
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        M = v.numeric_array(self.M, "M", real=True)
        n = M.shape[0] if M.ndim == 2 else -1
        if M.ndim != 2 or M.shape != (n, n) or n < 1:
            raise ValueError(f"M must be a square 2-D array; received shape {M.shape}")
        mats = {"M": M}
        for key in ("K", "C", "D"):
            val = getattr(self, key)
            arr = np.zeros((n, n)) if val is None else v.numeric_array(val, key, real=True)
            if arr.shape != (n, n):
                raise ValueError(f"{key} must have shape {(n, n)} like M; received {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{key} must be finite")
            mats[key] = arr
        if not np.all(np.isfinite(M)):
            raise ValueError("M must be finite")
        _check_mass(M, "M")
        for key, arr in mats.items():
            object.__setattr__(self, key, arr)

    @property
    def n(self) -> int:
        """Number of dofs."""
        return self.M.shape[0]

    def L(self, freqs: np.ndarray) -> np.ndarray:
        """Generalised damping ``L(ω) = ωC + D + L_extra(ω)``, shape (n_freq, n, n)."""
        w = v.omega(np.asarray(freqs, dtype=float))
        out = w[:, None, None] * self.C + self.D
        if self.L_extra is not None:
            out = out + self.L_extra(w)
        return out

    def S(self, freqs: np.ndarray) -> np.ndarray:
        """Dynamic stiffness ``K − ω²M + jL(ω)``, shape (n_freq, n, n) complex."""
        f = np.asarray(freqs, dtype=float)
        w = v.omega(f)
        return (self.K - (w**2)[:, None, None] * self.M) + 1j * self.L(f)

    def frf(self, freqs: np.ndarray, kind: str = "receptance") -> np.ndarray:
        """FRF matrix ``H`` of shape (n_freq, n, n) as receptance, mobility or accelerance."""
        f = v.freqs(freqs)
        v.choice("kind", kind, v.KINDS)
        return v.from_receptance(inv(self.S(f)), f, kind)

    def natural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies in Hz (ascending; rigid-body modes give ~0)."""
        lam = sla.eigh(self.K, self.M, eigvals_only=True)
        return np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)

    def modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Damped modes of the viscous part: natural frequencies (Hz) and damping ratios.

        Solves the quadratic eigenproblem ``(λ²M + λC + K)ψ = 0`` through its
        first-order form; returns the ``n`` poles with positive imaginary part,
        ordered by frequency, as ``|λ|/2π`` and ``−Re λ/|λ|``. Structural damping ``D``
        is included as ``K + jD`` (complex stiffness).
        """
        n = self.n
        Minv = np.linalg.inv(self.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ (self.K + 1j * self.D), -Minv @ self.C]])
        lam = np.linalg.eigvals(A)
        lam = lam[np.argsort(np.abs(lam))]
        # Keep one of each conjugate-like pair: the root with Im >= 0 (or the first for
        # overdamped / rigid-body roots).
        keep = lam[lam.imag >= -1e-9 * np.maximum(np.abs(lam), 1.0)][:n]
        mag = np.abs(keep)
        zeta = np.where(mag > 0, -keep.real / np.where(mag > 0, mag, 1.0), 0.0)
        return mag / (2 * np.pi), zeta

    def subset(self, dofs: Sequence[int]) -> np.ndarray:
        """Indices as an int array, validated against ``n``."""
        idx = np.asarray(dofs, dtype=int)
        if idx.ndim != 1 or idx.size == 0 or idx.min() < 0 or idx.max() >= self.n:
            raise ValueError(f"dofs must be indices in [0, {self.n}); received {list(dofs)}")
        if np.unique(idx).size != idx.size:
            raise ValueError(f"dofs must not repeat; received {list(dofs)}")
        return idx


def chain(
    masses: Sequence[float],
    springs: Sequence[float],
    *,
    grounded: tuple[bool, bool] = (True, False),
) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices of a spring–mass chain.

    Parameters
    ----------
    masses : sequence of float, length n
        Point masses in kg.
    springs : sequence of float
        Spring stiffnesses in N/m, from left to right: ``n − 1`` inter-mass springs plus
        one for each grounded end (``grounded=(left, right)``).
    grounded : (bool, bool)
        Whether the left / right end is attached to the ground by a spring.
        ``(True, False)`` is fixed–free, ``(False, False)`` free–free.

    Returns
    -------
    M, K : ndarray, shape (n, n)
    """
    m = np.asarray(masses, dtype=float)
    k = np.asarray(springs, dtype=float)
    n = m.size
    n_springs = n - 1 + int(grounded[0]) + int(grounded[1])
    if m.ndim != 1 or n < 1 or np.any(m <= 0):
        raise ValueError(f"masses must be a 1-D array of positive floats; received {m}")
    if k.shape != (n_springs,) or np.any(k <= 0):
        raise ValueError(
            f"springs must hold {n_springs} positive stiffnesses for {n} masses with "
            f"grounded={grounded}; received shape {k.shape}"
        )
    K = np.zeros((n, n))
    off = int(grounded[0])
    if grounded[0]:
        K[0, 0] += k[0]
    for i in range(n - 1):
        kk = k[off + i]
        K[i, i] += kk
        K[i + 1, i + 1] += kk
        K[i, i + 1] -= kk
        K[i + 1, i] -= kk
    if grounded[1]:
        K[-1, -1] += k[-1]
    return np.diag(m), K


def modal_damping(M: np.ndarray, K: np.ndarray, zeta: float | Sequence[float]) -> np.ndarray:
    """Viscous damping matrix giving each undamped mode the damping ratio ``zeta``.

    ``C = M Φ diag(2 ζ_r Ω_r) Φᵀ M`` with mass-normalised modes ``Φ`` (``ΦᵀMΦ = I``) and
    undamped circular frequencies ``Ω_r``. Rigid-body modes (Ω = 0) get no damping.
    """
    M = _check_mass(np.asarray(M, dtype=float), "M")
    K = np.asarray(K, dtype=float)
    if K.shape != M.shape or not np.all(np.isfinite(K)):
        raise ValueError(f"K must be a finite array of shape {M.shape} like M; received shape {K.shape}")
    try:
        z = np.broadcast_to(np.asarray(zeta, dtype=float), (M.shape[0],))
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"zeta must be a float or one ratio per mode ({M.shape[0]}); received {zeta!r}"
        ) from exc
    if not np.all(np.isfinite(z)) or np.any(z < 0):
        raise ValueError(f"zeta must be finite damping ratios >= 0; received {zeta!r}")
    lam, phi = sla.eigh(0.5 * (K + K.T), M)
    Om = np.sqrt(np.clip(lam, 0.0, None))
    C = M @ phi @ np.diag(2.0 * z * Om) @ phi.T @ M
    return 0.5 * (C + C.T)


def _check_mass(M: np.ndarray, name: str) -> np.ndarray:
    """``M`` if it is symmetric positive definite, else ``ValueError`` naming it."""
    scale = float(np.max(np.abs(M))) if M.size else 0.0
    if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * scale):
        raise ValueError(
            f"{name} must be symmetric; received max |{name} - {name}.T| = "
            f"{float(np.max(np.abs(M - M.T))):.3g}"
        )
    try:
        np.linalg.cholesky(0.5 * (M + M.T))
    except np.linalg.LinAlgError:
        lam = np.linalg.eigvalsh(0.5 * (M + M.T))
        raise ValueError(
            f"{name} must be positive definite (a mass matrix); "
            f"received smallest eigenvalue {lam[0]:.3g}"
        ) from None
    return M


def proportional_damping(M: np.ndarray, K: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """Rayleigh damping ``C = αM + βK``."""
    return alpha * np.asarray(M, dtype=float) + beta * np.asarray(K, dtype=float)


def seed_4dof(zeta: float = 0.02, k: float = 1.0e5, m: float = 1.0) -> System:
    """The seed's 4-dof fixed–free chain (its Fig. 5) with 2 % modal damping (Table 1).

    The seed states ``k = 2·10⁵ N/m`` and ``m = 1 kg``, but with those values the
    2 %-modal-damping matrix is √2 times Table 1. Table 1 is reproduced (to its one
    decimal) by ``k·m = 10⁵``: the default here is ``k = 10⁵ N/m, m = 1 kg``, which keeps
    every stated modal damping ratio at 2 %. See ``studies/table1.py``.
    """
    for name, val in (("k", k), ("m", m)):
        if not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be finite and > 0; received {val!r}")
    M, K = chain([m] * 4, [k] * 4, grounded=(True, False))
    C = modal_damping(M, K, zeta)
    return System(M, K, C, name="seed 4-dof chain", info={"k": k, "m": m, "zeta": zeta})


def seed_6dof(k: float = 1.0e5, m: float = 1.0, c_ratio: float = 5.0e-5) -> System:
    """The seed's 6-dof free–free chain (its Fig. 11) with ``C = 5·10⁻⁵ K``."""
    M, K = chain([m] * 6, [k] * 5, grounded=(False, False))
    return System(
        M, K, c_ratio * K, name="seed 6-dof free-free chain", info={"k": k, "m": m, "c_ratio": c_ratio}
    )


def random_system(
    n: int,
    seed: object = None,
    *,
    zeta: tuple[float, float] = (0.01, 0.05),
    nonproportional: float = 0.5,
) -> System:
    """A random grounded chain with random masses, springs and non-proportional damping.

    Masses are log-uniform in [0.5, 2] kg, springs in [0.5, 2]·10⁵ N/m; the damping is a
    modal damping matrix with ratios uniform in ``zeta`` plus a random positive
    semidefinite local dashpot part of relative size ``nonproportional``.
    """
    gen = v.rng(seed)
    n = v.positive_int(n, "n")
    masses = np.exp(gen.uniform(np.log(0.5), np.log(2.0), n))
    springs = 1e5 * np.exp(gen.uniform(np.log(0.5), np.log(2.0), n))
    M, K = chain(masses, springs, grounded=(True, False))
    C0 = modal_damping(M, K, gen.uniform(*zeta, n))
    # Local dashpots in parallel with the springs: a PSD, non-proportional addition.
    dash = gen.uniform(0.0, 1.0, n)
    _, Cd = chain(np.ones(n), dash, grounded=(True, False))
    scale = nonproportional * np.trace(C0) / max(np.trace(Cd), 1e-300)
    return System(M, K, C0 + scale * Cd, name=f"random {n}-dof chain")
