"""Array core of the modal layer: powers of jω, modal terms, the fit's design matrix."""

from __future__ import annotations

import numpy as np


def jw_power(w: np.ndarray, p: int) -> np.ndarray:
    """``(jω)^p`` for ``p`` in −2…2, written so that even powers stay real (exact ``−ω²``)."""
    if p == 0:
        return np.ones_like(w)
    if p == 2:
        return -(w**2)
    if p == -2:
        return -1.0 / w**2
    return 1j * w if p == 1 else -1j / w


def terms(fr: np.ndarray, zeta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``1 / (Ω_r² − ω² + 2jζ_r Ω_r ω)``, shape (n_freq, n_modes); ``fr`` in Hz, ``w`` in rad/s."""
    wr = 2 * np.pi * fr
    return 1.0 / (wr[None] ** 2 - w[:, None] ** 2 + 2j * zeta[None] * wr[None] * w[:, None])


def design(fr: np.ndarray, zeta: np.ndarray, w: np.ndarray, p: int) -> np.ndarray:
    """Basis of one element in the quantity ``(jω)^p H``: modes, lower and upper residual.

    Columns: ``(jω)^p D_r`` per mode, ``(jω)^(p−2)`` (the lower residual, a mass line:
    receptance ``−1/ω²``), ``(jω)^p`` (the upper residual, a constant receptance).
    Shape (n_freq, n_modes + 2), complex.
    """
    Dm = terms(fr, zeta, w)
    lower, upper = jw_power(w, p - 2), jw_power(w, p)
    return np.concatenate([upper[:, None] * Dm, lower[:, None] + 0j, upper[:, None] + 0j], 1)


def realify(B: np.ndarray) -> np.ndarray:
    """Stack real over imaginary parts along the first axis."""
    return np.concatenate([B.real, B.imag])
