"""Time windows for FRF estimation, as plain arrays, and the exponential window's damping.

A window spec is a name or a ``(name, parameter)`` tuple:

- ``"rect"``: ones.
- ``"hann"``: the periodic ("DFT-even") Hann window, identical to
  ``scipy.signal.get_window("hann", n)``.
- ``("force", width)``: ones for ``t < width`` seconds from the record start, zeros after
  (the force window of impact testing, which removes the noise after the hammer pulse).
- ``("exponential", tau)``: ``exp(−t/τ)`` with ``τ`` in seconds.

``t = n / fs`` for sample ``n``. An exponential window multiplies a decaying mode
``e^{λ t}`` by ``e^{−t/τ}``: every pole moves to ``λ − 1/τ``, so a mode of natural
frequency ``ω_r`` gains ``Δζ_r ≈ 1/(τ ω_r)`` of apparent damping; see
:func:`exponential_window_damping` for the exact shift.
"""

from __future__ import annotations

import numpy as np
import scipy.signal as ss

from .. import _validate as v

__all__ = ["window", "WINDOWS", "exponential_window_damping", "effective_averages"]

WINDOWS = ("rect", "hann", "force", "exponential")
_PARAM = {"force": "width", "exponential": "tau"}


def parse(spec: object, name: str = "window") -> tuple[str, float | None]:
    """Validate a window spec; return ``(name, parameter or None)``."""
    if isinstance(spec, str):
        kind, param = spec, None
    elif isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[0], str):
        kind, param = spec
    else:
        raise ValueError(
            f"{name} must be a name in {WINDOWS} or a (name, parameter) tuple; received {spec!r}"
        )
    v.choice(name, kind, WINDOWS)
    if kind in _PARAM:
        if param is None:
            raise ValueError(
                f"{name} {kind!r} needs its {_PARAM[kind]} in seconds: ({kind!r}, value); "
                f"received {spec!r}"
            )
        if isinstance(param, bool) or not isinstance(param, (int, float, np.floating, np.integer)):
            raise TypeError(f"{name} {_PARAM[kind]} must be a float; received {param!r}")
        param = float(param)
        if not np.isfinite(param) or param <= 0:
            raise ValueError(f"{name} {_PARAM[kind]} must be finite and > 0 s; received {param}")
        return kind, param
    if param is not None:
        raise ValueError(f"{name} {kind!r} takes no parameter; received {spec!r}")
    return kind, None


def window(spec: object, n_samples: int, fs: float) -> np.ndarray:
    """Window of ``n_samples`` samples at sampling rate ``fs`` (Hz) as a float array.

    Parameters
    ----------
    spec : str or (str, float)
        ``"rect"``, ``"hann"``, ``("force", width_s)`` or ``("exponential", tau_s)``.
    n_samples : int
        Window length.
    fs : float
        Sampling rate in Hz (sets the time axis of the force and exponential windows).

    Returns
    -------
    ndarray, shape (n_samples,)
    """
    kind, param = parse(spec)
    n = v.positive_int(n_samples, "n_samples")
    fs = v.real(fs, "fs", minimum=0.0, strict=True)
    t = np.arange(n) / fs
    if kind == "rect":
        return np.ones(n)
    if kind == "hann":
        return ss.get_window("hann", n)
    if kind == "force":
        return (t < param).astype(float)
    return np.exp(-t / param)


def exponential_window_damping(
    freqs_hz: object, zeta: object, tau: float
) -> tuple[np.ndarray, np.ndarray]:
    """Apparent natural frequency and damping ratio of modes seen through ``exp(−t/τ)``.

    A mode ``λ = −ζω + jω√(1−ζ²)`` becomes ``λ' = λ − 1/τ``. Equivalently the windowed
    FRF is that of ``M, C + (2/τ)M, K + C/τ + M/τ²`` (``H(s) → H(s + 1/τ)``), a
    mass-proportional addition ``Δζ_r = 1/(τ ω_r)`` to first order.

    Parameters
    ----------
    freqs_hz, zeta : array_like
        Natural frequencies (Hz, > 0) and damping ratios (< 1) of the modes.
    tau : float
        Window time constant in seconds.

    Returns
    -------
    freqs_hz, zeta : ndarray
        ``|λ'|/2π`` and ``−Re λ'/|λ'|``, exact.
    """
    f = np.asarray(freqs_hz, dtype=float)
    z = np.asarray(zeta, dtype=float)
    tau = v.real(tau, "tau", minimum=0.0, strict=True)
    if np.any(f <= 0) or np.any((z < 0) | (z >= 1)):
        raise ValueError("freqs_hz must be > 0 and zeta in [0, 1)")
    w = 2 * np.pi * f
    lam = -z * w + 1j * w * np.sqrt(1 - z**2) - 1.0 / tau
    return np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)


def effective_averages(
    windows: tuple[np.ndarray, ...], step: int, n_segments: int, n_blocks: int = 1
) -> float:
    """Welch's effective number of independent averages of overlapped windowed segments.

    For segments ``D = step`` samples apart, the correlation of the spectral products of
    adjacent white-noise segments is ``ρ(l) = Π_w c_w(l·D)`` over the windows of the
    product, with ``c_w(d) = Σ_n w[n] w[n+d] / Σ_n w[n]²`` (for an auto-spectrum both
    factors are the same window: Welch's ``ρ = |Σ w[n] w[n+D]|² / (Σ w[n]²)²``). Then
    ``n_eff = K / (1 + 2 Σ_{l=1}^{K−1} (1 − l/K) ρ(l))`` per block of ``K`` segments;
    blocks are independent, so the total is ``n_blocks · n_eff``.

    Parameters
    ----------
    windows : tuple of ndarray, each shape (L,)
        The windows of the two spectra of the product (force and response), or one
        window for an auto-spectrum. Windows are ``≥ 0``.
    step : int
        Samples between the starts of consecutive segments (``L − noverlap``).
    n_segments : int
        Segments per block, ``K``.
    n_blocks : int
        Independent blocks.

    Returns
    -------
    float
        ``n_eff`` in ``(0, n_blocks·K]``; ``n_blocks·K`` exactly without overlap.

    Notes
    -----
    Exact for white Gaussian signals; a good approximation for signals whose spectrum is
    smooth over the window's bandwidth. Neglects the correlation of lines near 0 Hz and
    Nyquist with their mirror images.
    """
    K = v.positive_int(n_segments, "n_segments")
    nb = v.positive_int(n_blocks, "n_blocks")
    D = v.positive_int(step, "step")
    lags = D * np.arange(1, K)
    rho = np.ones(lags.size)
    for w in windows:
        w = np.asarray(w, dtype=float)
        n = w.size
        W = np.fft.rfft(w, 2 * n)
        acf = np.fft.irfft(np.abs(W) ** 2, 2 * n)[:n]  # Σ w[m] w[m+d], d = 0 … n−1
        c = np.zeros(lags.size)
        inside = lags < n
        c[inside] = acf[lags[inside]] / acf[0]
        rho = rho * (c if len(windows) > 1 else c**2)
    ell = np.arange(1, K)
    return nb * K / (1.0 + 2.0 * np.sum((1.0 - ell / K) * rho))
