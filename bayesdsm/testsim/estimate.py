"""FRF estimation from multi-block, multi-input time data: H1, H2, Hv, multiple coherence.

Convention: time dependence ``exp(+jωt)``, the DFT ``X_k = Σ_n x_n e^{−j2πkn/N}``
(``numpy.fft``), and the cross-spectrum ``G_yx = E[Y Xᴴ]``, so ``G_yx[o, i] = E[Y_o X_i*]``
(``scipy.signal.csd(x, y)`` in SciPy's argument order). Then ``H1 = G_yx G_xx⁻¹``: with the
opposite conjugation the estimate would be ``conj(H)`` and the identified damping would
change sign.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _validate as v
from . import windows as win

__all__ = ["estimate_frf", "FRFEstimate", "METHODS"]

METHODS = ("H1", "H2", "Hv")


@dataclass(frozen=True, eq=False)
class FRFEstimate:
    """An FRF matrix estimated from time data.

    Attributes
    ----------
    freqs : ndarray, shape (n_freq,)
        DFT lines ``k·fs/nperseg`` in Hz, ``k = 1 … nperseg//2``: the 0 Hz line is dropped,
        so every value is > 0.
    H : ndarray, shape (n_freq, n_out, n_in), complex
        Response per unit force (units of the responses per N); ``H[k, o, i]``.
    coherence : ndarray, shape (n_freq, n_out)
        Multiple coherence of each output with all inputs, in [0, 1].
    Gxx : ndarray, shape (n_freq, n_in, n_in), complex
        One-sided input cross-spectral density matrix (N²/Hz), scaled like
        ``scipy.signal.csd(..., scaling="density")``.
    Gyx : ndarray, shape (n_freq, n_out, n_in), complex
        Output–input cross-spectral density ``E[Y Xᴴ]``.
    Gyy : ndarray, shape (n_freq, n_out, n_out), complex
        Output cross-spectral density matrix.
    method : str
        ``"H1"``, ``"H2"`` or ``"Hv"``.
    n_averages : int
        Number of averaged segments (blocks × segments per block).
    """

    freqs: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    Gxx: np.ndarray
    Gyx: np.ndarray
    Gyy: np.ndarray
    method: str
    n_averages: int


def _window_pair(window: object) -> tuple[object, object]:
    """A single spec (for both channels) or a ``(force_spec, response_spec)`` pair."""
    if isinstance(window, tuple) and len(window) == 2 and not isinstance(window[0], str):
        return window[0], window[1]
    if (
        isinstance(window, tuple)
        and len(window) == 2
        and isinstance(window[0], str)
        and isinstance(window[1], (str, tuple))
    ):
        return window[0], window[1]
    return window, window


def _segments(x: np.ndarray, nperseg: int, step: int, cyclic: int) -> np.ndarray:
    """(n_blocks, n_samples, n_ch) → (n_blocks·n_seg, nperseg, n_ch), cycles averaged."""
    L = nperseg * cyclic
    seg = np.lib.stride_tricks.sliding_window_view(x, L, axis=1)[:, ::step]  # (b, s, ch, L)
    seg = seg.reshape(*seg.shape[:3], cyclic, nperseg).mean(axis=3)
    return np.moveaxis(seg, 3, 2).reshape(-1, nperseg, x.shape[2])


def _check(forces: object, responses: object) -> tuple[np.ndarray, np.ndarray]:
    x = v.numeric_array(forces, "forces", ndim=3, real=True)
    y = v.numeric_array(responses, "responses", ndim=3, real=True)
    if x.shape[:2] != y.shape[:2]:
        raise ValueError(
            "forces and responses must share (n_blocks, n_samples); received shapes "
            f"{x.shape} and {y.shape}"
        )
    return x, y


def estimate_frf(
    forces: np.ndarray,
    responses: np.ndarray,
    fs: float,
    *,
    method: str = "H1",
    window: object = "hann",
    nperseg: int | None = None,
    overlap: float = 0.5,
    cyclic: int = 1,
) -> FRFEstimate:
    """Estimate the FRF matrix from forces and responses sampled in blocks.

    Each block is cut into segments of ``cyclic · nperseg`` samples overlapping by the
    fraction ``overlap``; with ``cyclic > 1`` the ``cyclic`` consecutive sub-records of a
    segment are averaged in the time domain first (cyclic averaging, which suppresses
    the leakage of the lines between the DFT lines). Each segment is windowed and
    transformed; the spectra are averaged over all segments of all blocks. No detrending.

    Parameters
    ----------
    forces : ndarray, shape (n_blocks, n_samples, n_in)
        Input forces in N.
    responses : ndarray, shape (n_blocks, n_samples, n_out)
        Responses (m, m/s or m/s²: ``H`` is then receptance, mobility or accelerance).
    fs : float
        Sampling rate in Hz.
    method : {"H1", "H2", "Hv"}
        ``H1 = G_yx G_xx⁻¹`` (unbiased by output noise); ``H2 = G_yy G_xy⁺`` (unbiased by
        input noise; needs ``n_out >= n_in``, a pseudo-inverse when ``n_out > n_in``);
        ``Hv``: per output, total least squares, the eigenvector of the smallest
        eigenvalue of ``[[G_xx, G_xy_o], [G_y_ox, G_y_oy_o]]``.
    window : str, (str, float) or pair of those
        A spec of :mod:`bayesdsm.testsim.windows` for both channels (``"rect"``,
        ``"hann"``, ``("force", width_s)``, ``("exponential", tau_s)``), or a pair
        ``(force_spec, response_spec)``, e.g. ``(("force", 0.01), ("exponential", 1.0))``.
    nperseg : int, optional
        Samples per (cycle of a) segment; default ``n_samples // cyclic`` (one segment
        per block).
    overlap : float
        Overlap of consecutive segments as a fraction in [0, 1); ``floor(overlap · L)``
        samples for segments of ``L`` samples, as ``noverlap`` in ``scipy.signal.csd``.
    cyclic : int
        Number of cycles averaged in the time domain per segment.

    Returns
    -------
    FRFEstimate
        On the lines ``k fs/nperseg``, ``k = 1 … nperseg//2`` (0 Hz dropped: all > 0).

    Raises
    ------
    ValueError
        For malformed data, bad options, ``n_out < n_in`` with ``"H2"``, or a singular
        input spectrum (fewer independent averages or excitations than inputs).
    """
    x, y = _check(forces, responses)
    fs = v.real(fs, "fs", minimum=0.0, strict=True)
    method = v.choice("method", method, METHODS)
    cyc = v.positive_int(cyclic, "cyclic")
    n_samples, n_in, n_out = x.shape[1], x.shape[2], y.shape[2]
    seg_len = v.positive_int(n_samples // cyc if nperseg is None else nperseg, "nperseg", 2)
    L = seg_len * cyc
    if L > n_samples:
        raise ValueError(f"nperseg × cyclic = {L} exceeds the block length n_samples = {n_samples}")
    if isinstance(overlap, bool) or not isinstance(overlap, (int, float, np.floating)):
        raise TypeError(f"overlap must be a float in [0, 1); received {overlap!r}")
    if not 0.0 <= float(overlap) < 1.0:
        raise ValueError(f"overlap must be in [0, 1); received {overlap}")
    if method == "H2" and n_out < n_in:
        raise ValueError(f"method 'H2' needs n_out >= n_in; received n_out={n_out}, n_in={n_in}")
    wx_spec, wy_spec = _window_pair(window)
    wx = win.window(wx_spec, seg_len, fs)
    wy = win.window(wy_spec, seg_len, fs)
    step = L - int(np.floor(float(overlap) * L))
    X = np.fft.rfft(_segments(x, seg_len, step, cyc) * wx[None, :, None], axis=1)[:, 1:]
    Y = np.fft.rfft(_segments(y, seg_len, step, cyc) * wy[None, :, None], axis=1)[:, 1:]
    n_avg = X.shape[0]
    # Raw averaged products; every estimate below is a ratio of them.
    Sxx = np.einsum("ski,skj->kij", X, X.conj()) / n_avg
    Syx = np.einsum("sko,ski->koi", Y, X.conj()) / n_avg
    Syy = np.einsum("sko,skp->kop", Y, Y.conj()) / n_avg
    sv = np.linalg.svd(Sxx, compute_uv=False)
    bad = sv[:, -1] <= 1e-12 * sv[:, 0]
    if np.any(bad):
        raise ValueError(
            f"forces: the input spectrum G_xx is singular on {int(bad.sum())} of {bad.size} lines: "
            f"{n_in} input(s) need at least {n_in} independent averages with independent "
            "(or, for impact, separately excited) inputs on every line"
        )
    H1 = np.linalg.solve(np.swapaxes(Sxx, 1, 2), np.swapaxes(Syx, 1, 2)).swapaxes(1, 2)
    Sxy = np.conj(np.swapaxes(Syx, 1, 2))
    coh = np.einsum("koi,kio->ko", H1, Sxy).real / np.maximum(
        np.einsum("koo->ko", Syy).real, np.finfo(float).tiny
    )
    if method == "H1":
        H = H1
    elif method == "H2":
        H = Syy @ np.linalg.pinv(Sxy)
    else:
        H = _hv(Sxx, Syx, Syy)
    freqs = np.fft.rfftfreq(seg_len, 1.0 / fs)[1:]
    # One-sided density scaling as scipy.signal.csd: 2/(fs Σw²), the Nyquist line not doubled.
    one = np.full(freqs.size, 2.0)
    if seg_len % 2 == 0:
        one[-1] = 1.0
    sx, sy = np.sum(wx**2), np.sum(wy**2)
    return FRFEstimate(
        freqs=freqs,
        H=H,
        coherence=np.clip(coh, 0.0, 1.0),
        Gxx=Sxx * (one / (fs * sx))[:, None, None],
        Gyx=Syx * (one / (fs * np.sqrt(sx * sy)))[:, None, None],
        Gyy=Syy * (one / (fs * sy))[:, None, None],
        method=method,
        n_averages=n_avg,
    )


def _hv(Sxx: np.ndarray, Syx: np.ndarray, Syy: np.ndarray) -> np.ndarray:
    """Hv (total least squares) per output row, vectorised over lines and outputs."""
    n_freq, n_out, n_in = Syx.shape
    G = np.zeros((n_freq, n_out, n_in + 1, n_in + 1), complex)
    G[:, :, :n_in, :n_in] = Sxx[:, None]
    G[:, :, n_in, :n_in] = Syx
    G[:, :, :n_in, n_in] = Syx.conj()
    G[:, :, n_in, n_in] = np.einsum("koo->ko", Syy)
    _, vecs = np.linalg.eigh(G)
    u = vecs[..., 0]  # eigenvector of the smallest eigenvalue, ∝ [hᴴ; −1]
    return np.conj(-u[..., :n_in] / u[..., n_in:])
