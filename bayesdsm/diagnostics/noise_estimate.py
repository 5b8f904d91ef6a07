"""Noise of a measured FRF matrix: estimated from its roughness, and its noise floor.

:func:`estimate_noise` reads the noise from the line-to-line roughness of ``H``;
:func:`receptance_noise` gives the noise of a :class:`~bayesdsm._prepare.Measurement`
(given, or estimated) on the receptance; :func:`noise_floor` is the expected spectral
norm of the noise matrix on each line, below which a singular value of ``H`` is noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._prepare import Measurement, prepare

__all__ = [
    "NoiseEstimate",
    "estimate_noise",
    "receptance_noise",
    "noise_floor",
    "floor_from_var",
    "MIN_LINES_FOR_NOISE",
]

#: Orders of the finite differences used to estimate the noise (the smallest estimate
#: wins: a higher order removes more of the smooth FRF, a lower one is less local).
DIFF_ORDERS = (2, 3, 4, 5, 6, 7, 8)
#: Quantile of ``|z|²`` used by the noise estimate (lines near resonances and element
#: anti-resonances, where the grid does not resolve H, sit in the upper tail).
NOISE_QUANTILE = 0.25
#: Fewer lines than this: the noise is not estimated (``noise_floor`` is ``None``).
MIN_LINES_FOR_NOISE = 16


@dataclass(frozen=True, eq=False)
class NoiseEstimate:
    """Noise estimated from an FRF matrix by :func:`estimate_noise`.

    Attributes
    ----------
    model : str
        ``"relative"`` (sd ``r·|H|``, the contract's float reading) or ``"absolute"``
        (a constant sd per element, e.g. "a % of the dynamic range").
    level : float or None
        ``r`` for the relative model, else ``None``.
    std : ndarray, shape (n_freq, n_out, n_in)
        Absolute complex standard deviation of every element, in the units of ``H``.
    quartile_ratio : dict of str to float
        ``Q75/Q25`` of the normalised squared differences under each model; ``4.82``
        (that of ``Exp(1)``) for the right one.
    """

    model: str
    level: float | None
    std: np.ndarray
    quartile_ratio: dict[str, float]


#: Q75/Q25 of an Exp(1) variable: ln 4 / ln(4/3).
_EXP_QUARTILE_RATIO = np.log(4.0) / np.log(4.0 / 3.0)


def estimate_noise(H: np.ndarray, freqs: np.ndarray, *, kind: str = "receptance") -> NoiseEstimate:
    """Estimate the noise of an FRF matrix from its line-to-line roughness.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n_out, n_in), complex
        FRF matrix (need not be square), in the units of ``kind``; lines evenly spaced.
    freqs : ndarray, shape (n_freq,)
        Lines in Hz (validated).
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H`` (validated; the estimate is in the units of ``H``).

    Returns
    -------
    NoiseEstimate

    Notes
    -----
    The FRF is smooth from line to line where the grid resolves it; the noise is not.
    The ``p``-th finite difference ``Δᵖ H_k = Σ_m a_m H_{k+m}`` (binomial ``a_m``)
    removes a local polynomial of degree ``p − 1``. Two noise models are fitted:

    - relative, sd ``r|H|``: ``z = Δᵖ H / √(Σ a_m² |H_{k+m}|²)`` is circular complex with
      ``|z|² ~ r²·Exp(1)``, pooled over lines and elements;
    - absolute, a constant sd ``σ_ij`` per element: ``|Δᵖ H_ij|² / Σ a_m² ~ σ_ij² Exp(1)``
      over the lines of each element.

    Each scale comes from the lower quartile (``q = 0.25``, ``−ln(1 − q)`` times the scale
    for Exp(1)), so that resonances and anti-resonances the grid does not resolve sit in
    the upper tail; the smallest estimate over ``p = 2…8`` is kept. The model whose
    normalised ``|z|²`` has the quartile ratio closest to Exp(1)'s (4.82) is chosen:
    under the wrong model ``|z|²`` is a scale mixture with a much larger ratio (30–150
    seen on the seed's chains, against 4.8–7 under the right one). Where the grid does
    not resolve the resonances the estimate is biased up (+10 to +30 % seen with 2 lines
    per half-power bandwidth, < 3 % with 8).
    """
    m = prepare(H, freqs, kind=kind, n_damping=None, square=False, nonsingular=False)
    if m.n_freq < MIN_LINES_FOR_NOISE:
        raise ValueError(
            f"H has {m.n_freq} lines; estimating the noise needs at least "
            f"{MIN_LINES_FOR_NOISE} (pass noise= instead)"
        )
    return _estimate(m.H)


def _estimate(H: np.ndarray) -> NoiseEstimate:
    tiny = 10 * np.finfo(float).eps
    mag2 = np.abs(H) ** 2
    q = NOISE_QUANTILE
    scale = -np.log1p(-q)
    rel = (np.inf, np.inf)  # (r², quartile ratio)
    ab = (np.inf, np.inf, None)  # (mean σ², quartile ratio, σ² per element)
    n_freq = H.shape[0]
    for p in DIFF_ORDERS:
        if n_freq <= p + 8:
            break
        a = np.array([(-1.0) ** m * _binom(p, m) for m in range(p + 1)])
        m_len = n_freq - p
        D2 = np.abs(sum(a[m] * H[m : m + m_len] for m in range(p + 1))) ** 2
        V = sum(a[m] ** 2 * mag2[m : m + m_len] for m in range(p + 1))
        good = V > 0
        if np.any(good):
            z = D2[good] / V[good]
            q25, q75 = np.quantile(z, [q, 0.75])
            if q25 > 0 and q25 / scale < rel[0]:
                rel = (q25 / scale, q75 / q25)
        za = D2 / np.sum(a**2)
        s2 = np.quantile(za, q, axis=0) / scale
        if np.all(s2 > 0):
            zn = za / s2
            q25, q75 = np.quantile(zn, [q, 0.75])
            if np.mean(s2) < ab[0]:
                ab = (float(np.mean(s2)), q75 / q25, s2)
    ratios = {"relative": float(rel[1]), "absolute": float(ab[1])}
    if ab[2] is not None and abs(np.log(ab[1] / _EXP_QUARTILE_RATIO)) < abs(
        np.log(rel[1] / _EXP_QUARTILE_RATIO)
    ):
        std = np.broadcast_to(np.sqrt(ab[2]), H.shape).copy()
        return NoiseEstimate("absolute", None, std, ratios)
    r = float(np.sqrt(max(rel[0], tiny**2))) if np.isfinite(rel[0]) else tiny
    return NoiseEstimate("relative", r, r * np.abs(H), ratios)


def _binom(p: int, m: int) -> float:
    out = 1.0
    for i in range(m):
        out = out * (p - i) / (i + 1)
    return out


def receptance_noise(m: Measurement) -> tuple[np.ndarray | None, float | None, str]:
    """The noise of a measurement on its receptance: sd, relative level and model.

    Returns
    -------
    sigma : ndarray, shape (n_freq, n_out, n_in), or None
        Absolute complex standard deviation of each element of the receptance (m/N):
        the given one, or the one :func:`estimate_noise` finds in ``m.H`` (in the units
        of ``m.kind``) divided by ``ω^p``. ``None`` when the noise is unknown and there
        are fewer than :data:`MIN_LINES_FOR_NOISE` lines to estimate it from.
    level : float or None
        The relative level ``r`` (given, or estimated under the relative model).
    model : str
        ``"given"``, or the estimated ``"relative"`` or ``"absolute"``.
    """
    if m.noise_std is not None:
        return m.noise_std, m.noise_level, "given"
    if m.n_freq < MIN_LINES_FOR_NOISE:
        return None, None, "relative"
    est = _estimate(m.H)
    return est.std / (m.omega**m.power)[:, None, None], est.level, est.model


def noise_floor(sigma: np.ndarray) -> np.ndarray:
    """Expected spectral norm of a noise matrix per line, shape (n_freq,).

    ``max_i ‖σ_i·‖₂ + max_j ‖σ_·j‖₂`` for complex standard deviations ``σ`` of shape
    (n_freq, n, n); ``2σ√n`` for i.i.d. entries.
    """
    return floor_from_var(sigma**2)


def floor_from_var(var: np.ndarray) -> np.ndarray:
    """:func:`noise_floor` from the variances ``σ²``, shape (..., n, n) → (...)."""
    return np.sqrt(var.sum(axis=-1).max(axis=-1)) + np.sqrt(var.sum(axis=-2).max(axis=-1))
