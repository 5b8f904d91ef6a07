"""Result types of the deterministic pipeline and its Monte Carlo driver.

Result objects are frozen dataclasses: their fields are the promise; arrays in them are
not to be modified in place.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _validate as v
from .model.damping import MODELS
from .model.damping import get as get_damping

__all__ = ["DSMResult", "MonteCarloResult", "Failure", "DAMPING_MODELS"]

#: Damping models of ``dsm``, ``identify`` and the Monte Carlo driver.
DAMPING_MODELS = tuple(MODELS)


def basis(omega: np.ndarray, damping: str, order: int | None) -> np.ndarray:
    """Regression basis of L(ω) for a damping model, shape (n_freq, P).

    Columns: viscous ``[ω]``; structural ``[1]``; viscous+structural ``[ω, 1]``;
    poly ``[1, ω, …, ω^order]`` (see :meth:`bayesdsm.model.damping.DampingModel.basis`).
    """
    return get_damping(damping).basis(omega, order)


@dataclass(frozen=True, eq=False)
class DSMResult:
    """Deterministic DSM identification (seed Eqs. 2–4 and 14).

    Attributes
    ----------
    freqs : ndarray, shape (n_freq,)
        Frequency lines in Hz.
    S : ndarray, shape (n_freq, n, n), complex
        Dynamic stiffness ``H⁻¹`` (N/m) of the receptance.
    L : ndarray, shape (n_freq, n, n)
        ``Imag S``: the generalised damping matrix (N/m); PSD for a passive structure.
    C : ndarray, shape (n, n), or None
        Viscous damping (N s/m) for the viscous models.
    D : ndarray, shape (n, n), or None
        Structural damping (N/m) for the structural models.
    coef : ndarray, shape (order + 1, n, n), or None
        For ``damping="poly"``: ``L(ω) ≈ Σ_p coef[p] ω^p`` with ω in rad/s.
    K : ndarray, shape (n, n)
        Stiffness (N/m) from Eq. 14.
    M : ndarray, shape (n, n)
        Mass (kg) from Eq. 14.
    damping : str
        The damping model fitted.
    coef_cov : ndarray, shape (n, n, P, P)
        Covariance of each element's L(ω) regression coefficients, from its residual
        scatter: ``σ̂²_ij (XᵀX)⁻¹``. Coefficient order: viscous ``[C]``, structural
        ``[D]``, viscous+structural ``[C, D]``, poly ``[A_0 … A_order]``.
    """

    freqs: np.ndarray
    S: np.ndarray
    L: np.ndarray
    C: np.ndarray | None
    D: np.ndarray | None
    coef: np.ndarray | None
    K: np.ndarray
    M: np.ndarray
    damping: str
    coef_cov: np.ndarray

    @property
    def order(self) -> int | None:
        """Polynomial order of the poly model, else ``None``."""
        return None if self.coef is None else self.coef.shape[0] - 1

    def L_fit(self, freqs: np.ndarray | None = None) -> np.ndarray:
        """The fitted model of ``L(ω)`` on ``freqs`` (default: the data's lines)."""
        f = self.freqs if freqs is None else v.freqs(freqs)
        X = basis(v.omega(f), self.damping, self.order)
        return np.einsum("kp,pij->kij", X, self._stacked())

    def _stacked(self) -> np.ndarray:
        return get_damping(self.damping).stacked({"C": self.C, "D": self.D, "coef": self.coef})


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Distribution of the DSM pipeline's output under repeated noise realisations.

    Attributes
    ----------
    C, D, coef, K, M : ndarray, shape (n_real, ...) or None
        Identified matrices of each realisation (``None`` where the model has none).
    L_mean, L_std : ndarray, shape (n_freq, n, n)
        Mean and standard deviation of ``L(ω) = Imag H⁻¹`` over the realisations.
    L_quantiles : ndarray, shape (3, n_freq, n, n)
        5 %, 50 % and 95 % quantiles of ``L(ω)`` (from the first ``n_quantile``
        realisations).
    freqs : ndarray, shape (n_freq,)
    damping : str
    noise : str
        Description of the noise model used.
    reading : str
        Reading of the noise level (see :func:`bayesdsm.noise_std`).
    noise_std : ndarray, shape (n_freq, n, n), or None
        Complex standard deviation of the noise on each line and element, in the units
        of the input FRF; real and imaginary parts each ``noise_std/√2``.
    n_quantile : int
        Number of realisations behind ``L_quantiles``.
    """

    C: np.ndarray | None
    D: np.ndarray | None
    coef: np.ndarray | None
    K: np.ndarray
    M: np.ndarray
    L_mean: np.ndarray
    L_std: np.ndarray
    L_quantiles: np.ndarray
    freqs: np.ndarray
    damping: str
    noise: str
    reading: str = "line"
    noise_std: np.ndarray | None = None
    n_quantile: int = 0

    @property
    def n_real(self) -> int:
        """Number of realisations."""
        return self.K.shape[0]

    def _field(self, name: str) -> np.ndarray:
        v.choice("name", name, ("C", "D", "coef", "K", "M"))
        val = getattr(self, name)
        if val is None:
            raise ValueError(f"{name} was not identified by the {self.damping!r} model")
        return val

    def mean(self, name: str = "C") -> np.ndarray:
        """Mean over the realisations of ``C``, ``D``, ``coef``, ``K`` or ``M``."""
        return self._field(name).mean(axis=0)

    def std(self, name: str = "C") -> np.ndarray:
        """Standard deviation (``ddof=1``) over the realisations."""
        return self._field(name).std(axis=0, ddof=1 if self.n_real > 1 else 0)

    def interval(self, name: str = "C", prob: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
        """Equal-tailed interval ``(lo, hi)`` of probability ``prob``, each shaped like one draw."""
        p = v.probability(prob)
        lo, hi = np.quantile(self._field(name), [(1 - p) / 2, (1 + p) / 2], axis=0)
        return lo, hi


@dataclass(frozen=True)
class Failure:
    """A dataset of a batch (:func:`bayesdsm.identify_many`) that raised instead.

    Attributes
    ----------
    index : int
        Position of the dataset in the batch (0-based).
    error : str
        Name of the exception type, e.g. ``"ValueError"``.
    message : str
        The exception's message.
    traceback : str
        The formatted traceback, from the process that ran the dataset (not shown by
        ``repr``).
    """

    index: int
    error: str
    message: str
    traceback: str = field(default="", repr=False, compare=False)

    def __str__(self) -> str:
        return f"dataset {self.index}: {self.error}: {self.message}"
