"""Pole helpers: per-element local poles, pairing the modes of two tests, peak interpolation."""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from .fit import _elements


def local_poles(H: np.ndarray, freqs: np.ndarray, near_hz: float, *, half_hz: float = 3.0) -> np.ndarray:
    """Natural frequency (Hz) of the mode near ``near_hz`` in each element, by a local Levy fit.

    On the lines within ``half_hz`` of ``near_hz`` one mode of accelerance,
    ``A = −ω² ψ / (Ω² − ω² + 2jσω)``, is linearised as ``A (Ω² + 2jσω) + ω² ψ = A ω²``
    and solved for real ``Ω², σ`` and complex ``ψ``, element by element (a spread of the
    results over the elements of a column says that the mode moves with the roving
    sensor).

    Parameters
    ----------
    H : ndarray, complex, shape (n_freq, n_points)
        A row or column of accelerance.
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.
    near_hz, half_hz : float
        Centre and half-width (Hz) of the band.

    Returns
    -------
    ndarray, shape (n_points,)
        ``√max(Ω², 0) / 2π`` of each element.
    """
    A, f = _elements(H, freqs)
    fr = v.real(near_hz, "near_hz", minimum=0.0, strict=True)
    half = v.real(half_hz, "half_hz", minimum=0.0, strict=True)
    k = np.abs(f - fr) <= half
    if k.sum() < 3:
        raise ValueError(f"near_hz={fr:g} ± half_hz={half:g} holds {k.sum()} lines; at least 3 needed")
    w = 2 * np.pi * f[k]
    out = np.empty(A.shape[1])
    for j in range(A.shape[1]):  # a loop over elements; each is a 4-unknown least squares
        a = A[k, j]
        X = np.concatenate(
            [
                np.stack([a.real, -2 * a.imag * w, w**2, 0 * w], 1),
                np.stack([a.imag, 2 * a.real * w, 0 * w, w**2], 1),
            ]
        )
        y = np.concatenate([a.real * w**2, a.imag * w**2])
        sol = np.linalg.lstsq(X, y, rcond=None)[0]
        out[j] = np.sqrt(max(sol[0], 0.0)) / (2 * np.pi)
    return out


def pair_modes(
    a_hz: np.ndarray, b_hz: np.ndarray, *, rel: float = 0.03, abs_hz: float = 1.0
) -> list[tuple[int, int]]:
    """Pairs ``(i, j)`` of modes of two tests: ``b_hz[j]`` nearest to ``a_hz[i]``, within tolerance.

    A pair is kept when ``|b_j − a_i| < rel·a_i + abs_hz``. A mode of ``b`` may pair with
    more than one mode of ``a`` when they crowd; modes without partner are left out.
    """
    a = v.numeric_array(a_hz, "a_hz", ndim=1, real=True)
    b = v.numeric_array(b_hz, "b_hz", ndim=1, real=True)
    r = v.real(rel, "rel", minimum=0.0)
    t = v.real(abs_hz, "abs_hz", minimum=0.0)
    nearest = np.argmin(np.abs(b[None] - a[:, None]), axis=1)
    return [(i, int(j)) for i, j in enumerate(nearest) if abs(b[j] - a[i]) < r * a[i] + t]


def parabolic_peaks(
    h: np.ndarray, freqs: np.ndarray, near_hz: np.ndarray, *, half_hz: float = 3.0
) -> tuple[np.ndarray, np.ndarray]:
    """Peak frequency and height of ``|h|`` near each of ``near_hz`` (model-free).

    The largest line within ``half_hz`` of each frequency, refined by the parabola
    through it and its two neighbours (on a uniform grid).

    Parameters
    ----------
    h : ndarray, complex, shape (n_freq,)
        One FRF element.
    freqs : ndarray, shape (n_freq,)
        Lines in Hz, uniformly spaced.
    near_hz : ndarray, shape (n_peaks,)
        Where to look.
    half_hz : float
        Half-width (Hz) of the search band around each.

    Returns
    -------
    peak_hz, height : ndarray, shape (n_peaks,)
    """
    x = v.numeric_array(h, "h", ndim=1)
    f = v.freqs(freqs, x.size)
    near = v.numeric_array(near_hz, "near_hz", ndim=1, real=True)
    half = v.real(half_hz, "half_hz", minimum=0.0, strict=True)
    at, height = np.empty(near.size), np.empty(near.size)
    for n, fr in enumerate(near):  # a loop over the peaks
        k = np.flatnonzero(np.abs(f - fr) <= half)
        if k.size < 3:
            raise ValueError(f"near_hz[{n}]={fr:g} ± half_hz={half:g} holds fewer than 3 lines")
        m = np.abs(x[k])
        i = int(np.clip(np.argmax(m), 1, m.size - 2))
        y0, y1, y2 = m[i - 1], m[i], m[i + 1]
        den = y0 - 2 * y1 + y2
        d = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        at[n] = f[k[i]] + d * (f[1] - f[0])
        height[n] = y1 - 0.25 * (y0 - y2) * d
    return at, height
