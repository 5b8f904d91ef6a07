"""The Hann window's leakage bias on the decay rate of a lightly damped mode (random tests, H1)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from .. import _validate as v
from ._basis import realify


def hanning_kernel(
    record_s: float, *, nfine: int = 6, half_bins: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``ν`` (Hz) and weights of the normalised power ``|W(ν)|²`` of a Hann window.

    For a white-noise force and the H1 estimator (many averages), the expected FRF
    estimate is the true FRF convolved with this kernel: ``E Ĥ(f) = Σ_ν K(ν) H(f − ν)``.

    Parameters
    ----------
    record_s : float
        Record length ``T`` (s); the lines are ``1/T`` apart.
    nfine : int
        Kernel samples per line spacing.
    half_bins : int
        Half-width of the kernel in lines (side lobes beyond 3 lines carry ~1e-3 of the
        power).

    Returns
    -------
    nu, K : ndarray, shape (2 · half_bins · nfine + 1,)
        ``K`` sums to 1.
    """
    T = v.real(record_s, "record_s", minimum=0.0, strict=True)
    nf = v.positive_int(nfine, "nfine")
    hb = v.positive_int(half_bins, "half_bins")
    nu = np.arange(-hb * nf, hb * nf + 1) / (T * nf)
    t = (np.arange(2048) + 0.5) / 2048 * T
    W = np.exp(-2j * np.pi * nu[:, None] * t[None]) @ (np.sin(np.pi * t / T) ** 2)
    K = np.abs(W) ** 2
    return nu, K / K.sum()


def hanning_bias(sigma: float, natural_hz: float, record_s: float) -> float:
    """Apparent decay rate (1/s) of one mode measured with a Hann window on records of ``T`` s.

    The mode's receptance ``1/(Ω² − ω² + 2jσω)`` convolved with :func:`hanning_kernel`
    (16 samples per line, ±4 lines), sampled every ``1/T`` Hz within ±10 lines of
    ``natural_hz`` and refitted by one mode (free frequency, decay rate and scale).
    Leakage convolves with a positive kernel, so the apparent σ is never below the true.
    """
    s = v.real(sigma, "sigma", minimum=0.0, strict=True)
    fr = v.real(natural_hz, "natural_hz", minimum=0.0, strict=True)
    T = v.real(record_s, "record_s", minimum=0.0, strict=True)
    nu, K = hanning_kernel(T, nfine=16, half_bins=4)
    f = fr + np.arange(-10, 11) / T
    wr = 2 * np.pi * fr
    wf = 2 * np.pi * (f[:, None] - nu[None])
    Hs = (1.0 / (wr**2 - wf**2 + 2j * s * wf)) @ K
    w = 2 * np.pi * f

    def res(th):
        m = 1.0 / ((2 * np.pi * th[0]) ** 2 - w**2 + 2j * th[1] * w)
        c = np.vdot(m, Hs) / np.vdot(m, m)
        return realify((Hs - c * m)[:, None]).ravel() / np.abs(Hs).max()

    return float(least_squares(res, [fr, s], x_scale=[1.0, s]).x[1])


def hanning_table(record_s: float, *, natural_hz: float = 300.0) -> tuple[np.ndarray, np.ndarray]:
    """True against apparent decay rate under the Hann leakage bias, for interpolation.

    Returns ``(sigma_true, sigma_apparent)``, each shape (36,), ``sigma_true`` geometric
    from 0.05 to 400 1/s; both increasing. The bias depends on σ and ``T`` and barely on
    the frequency of a mode well above ``1/T``; it is evaluated at ``natural_hz``. Use
    ``np.interp(s, *table)`` for the apparent value and ``np.interp(s, table[1],
    table[0])`` for the inverse. The apparent σ of an undamped mode is ``table[1][0]``
    (the floor: the shaker test cannot resolve a damping below it).
    """
    T = v.real(record_s, "record_s", minimum=0.0, strict=True)
    fr = v.real(natural_hz, "natural_hz", minimum=0.0, strict=True)
    sig = np.geomspace(0.05, 400.0, 36)
    return sig, np.array([hanning_bias(x, fr, T) for x in sig])
