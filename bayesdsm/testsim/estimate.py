"""FRF estimation from multi-block, multi-input time data: H1, H2, Hv, multiple coherence.

Convention: time dependence ``exp(+jωt)``, the DFT ``X_k = Σ_n x_n e^{−j2πkn/N}``
(``numpy.fft``), and the cross-spectrum ``G_yx = E[Y Xᴴ]``, so ``G_yx[o, i] = E[Y_o X_i*]``
(``scipy.signal.csd(x, y)`` in SciPy's argument order). Then ``H1 = G_yx G_xx⁻¹``: with the
opposite conjugation the estimate would be ``conj(H)`` and the identified damping would
change sign.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .. import _validate as v
from . import windows as win
from ._estimate_checks import validate_estimate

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
    fs : float or None
        Sampling rate in Hz (``None`` if unrecorded, e.g. read from a file without it).
    nperseg : int or None
        Samples per segment (per cycle with cyclic averaging); ``freqs`` lie on the grid
        ``k·fs/nperseg``, ``1 ≤ k ≤ nperseg//2``.
    overlap : float
        Overlap of consecutive segments as a fraction in [0, 1).
    window_force, window_response : window spec or None
        The specs of :mod:`bayesdsm.testsim.windows` applied to the forces and to the
        responses, as given to :func:`estimate_frf` (e.g. ``("exponential", 1.0)``);
        their parameters are in :attr:`window_parameters`.
    n_effective : float or None
        Effective number of independent averages (Welch's formula for overlapped
        windowed segments, :func:`bayesdsm.testsim.windows.effective_averages`);
        ``n_averages`` when not given. At most ``n_averages``.
    kind : {"receptance", "mobility", "accelerance"}
        What ``H`` is (displacement, velocity or acceleration per unit force).
    cyclic : int
        Cycles averaged in the time domain per segment.

    Raises
    ------
    ValueError
        On construction, naming the field: shapes that do not match ``(n_freq, n_out,
        n_in)``, non-finite values, coherence outside [0, 1] beyond round-off, averages
        ``< 1``, ``n_effective`` outside ``(0, n_averages]``, an unknown ``method`` or
        ``kind``, or ``freqs`` off the grid ``k·fs/nperseg``.
    """

    freqs: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    Gxx: np.ndarray
    Gyx: np.ndarray
    Gyy: np.ndarray
    method: str
    n_averages: int
    fs: float | None = None
    nperseg: int | None = None
    overlap: float = 0.0
    window_force: object = None
    window_response: object = None
    n_effective: float | None = None
    kind: str = "receptance"
    cyclic: int = 1

    def __post_init__(self) -> None:
        validate_estimate(self, METHODS)

    @property
    def window_parameters(self) -> dict[str, float | None]:
        """The windows' parameters in seconds: ``{"force": …, "response": …}``.

        The force window's width, or the exponential window's ``τ``; ``None`` for
        ``"rect"``/``"hann"`` or an unrecorded window.
        """
        return {
            side: None if spec is None else win.parse(spec, f"window_{side}")[1]
            for side, spec in (("force", self.window_force), ("response", self.window_response))
        }

    @property
    def exponential_tau(self) -> float | None:
        """``τ`` (s) of an exponential response window ``e^{−t/τ}`` (an impact test), else ``None``."""
        spec = self.window_response
        name = spec if isinstance(spec, str) else (spec[0] if spec else None)
        tau = self.window_parameters["response"]
        return float(tau) if name == "exponential" and tau else None

    def select(self, lines: object) -> FRFEstimate:
        """The estimate on a subset of its lines, every per-line field sliced alike.

        ``freqs``, ``H``, ``coherence``, ``Gxx``, ``Gyx`` and ``Gyy`` are indexed by
        ``lines``; the record's description (``fs``, ``nperseg``, windows, averages,
        ``kind``, …) is kept, so :meth:`row_covariance` and :meth:`std` of the result
        are those of this estimate on the kept lines, and the lines stay on the grid
        ``k·fs/nperseg``.

        Parameters
        ----------
        lines : slice, array of int or array of bool, shape (n_freq,)
            The lines to keep: a slice (``slice(None, None, 2)``: every second line),
            increasing indices into ``freqs``, or a boolean mask of ``n_freq`` entries.

        Returns
        -------
        FRFEstimate
            A new estimate (this one is not changed) on the kept lines, in the order
            of ``freqs``.

        Raises
        ------
        ValueError
            If ``lines`` keeps no line, is a mask of the wrong length, holds indices
            that are out of range, repeated or not increasing, or is neither a slice
            nor integer or boolean.
        """
        n = self.freqs.size
        if isinstance(lines, slice):
            keep = np.arange(n)[lines]
            if keep.size > 1 and keep[1] < keep[0]:
                keep = keep[::-1]  # a negative step: keep the increasing order of freqs
        else:
            arr = np.asarray(lines)
            if arr.dtype == bool:
                if arr.shape != (n,):
                    raise ValueError(
                        f"lines: a boolean mask must have shape ({n},) (one entry per line); "
                        f"received {arr.shape}"
                    )
                keep = np.flatnonzero(arr)
            elif arr.ndim == 1 and (arr.size == 0 or np.issubdtype(arr.dtype, np.integer)):
                keep = arr.astype(int)
                if keep.size and (keep.min() < -n or keep.max() >= n):
                    raise ValueError(
                        f"lines: indices must be in [0, {n}) (n_freq = {n}); received "
                        f"{keep.min()} to {keep.max()}"
                    )
                keep = np.where(keep < 0, keep + n, keep)
                if np.any(np.diff(keep) <= 0):
                    raise ValueError("lines: indices must be strictly increasing (no repeats)")
            else:
                raise ValueError(
                    "lines must be a slice, a 1-d array of int indices or a boolean mask of "
                    f"n_freq = {n} entries; received dtype {arr.dtype}, shape {arr.shape}"
                )
        if keep.size == 0:
            raise ValueError(f"lines keeps none of the {n} lines")
        return dataclasses.replace(
            self,
            freqs=self.freqs[keep],
            H=self.H[keep],
            coherence=self.coherence[keep],
            Gxx=self.Gxx[keep],
            Gyx=self.Gyx[keep],
            Gyy=self.Gyy[keep],
        )

    def band(self, f_lo: float, f_hi: float) -> FRFEstimate:
        """The estimate on the lines with ``f_lo <= freqs <= f_hi`` (Hz): :meth:`select`.

        Raises
        ------
        ValueError
            If the limits are not finite with ``f_lo < f_hi``, or no line lies between
            them.
        """
        lo, hi = float(f_lo), float(f_hi)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"band: need finite f_lo < f_hi (Hz); received ({f_lo!r}, {f_hi!r})")
        keep = (self.freqs >= lo) & (self.freqs <= hi)
        if not keep.any():
            raise ValueError(
                f"band: no line in [{lo:g}, {hi:g}] Hz; the estimate has "
                f"{self.freqs[0]:g}-{self.freqs[-1]:g} Hz"
            )
        return self.select(keep)

    def row_covariance(self, *, corrected: bool = True) -> np.ndarray:
        """First-order covariance of the H1 errors along each row of ``H``.

        ``C[k, o, j, l] = E[δH_oj conj(δH_ol)] = G_vv,o conj([G_xx⁻¹]_jl) / d``, with the
        output-noise spectrum ``G_vv,o = G_yy,oo (1 − γ²_o)`` (``γ²_o`` the multiple
        coherence of output ``o``) and ``n_d = n_effective`` (Bendat & Piersol, Random
        Data, §9.3; Pintelon & Schoukens, System Identification, ch. 2). The errors of
        one output's row are correlated through ``G_xx⁻¹``; different outputs are
        independent when their noises are. Spectra enter in the raw (window-power)
        scaling of the estimator, so different force and response windows are allowed.

        Parameters
        ----------
        corrected : bool
            ``d = n_d − n_in`` (default): ``G_vv,o`` is estimated from the same averages
            as H, and its expectation is ``(1 − n_in/n_d)`` times the true noise
            spectrum, as a regression's residual variance; the textbook formula
            (``False``, ``d = n_d``) is then low by ``√(1 − n_in/n_d)`` in σ. Measured
            with 16 non-overlapped averages of 4 inputs: median ``|δH|/σ`` 0.96 with
            ``d = n_d`` and 0.84 with ``d = n_d − n_in``, against 0.84 for a correct σ.

        Returns
        -------
        ndarray, shape (n_freq, n_out, n_in, n_in), complex
            Hermitian positive semi-definite per line and output, in (units of H)².

        Raises
        ------
        ValueError
            If ``method`` is not ``"H1"`` (the H2 and Hv error models are not
            implemented), or if ``corrected`` and ``n_effective <= n_in``.

        Notes
        -----
        Approximations: first order in the noise, a large number of averages, Gaussian
        signals, no input noise, no bias (leakage, the window's spectral kernel and
        nonlinearity are not errors of this model), and no correlation between
        neighbouring lines (which a window causes). σ is itself estimated, from about
        ``2(n_d − n_in)`` real degrees of freedom, so ``|δH|²/σ²`` is F-distributed
        rather than Exp(1). With few averages (the UFSC hammer
        test used 3) the H1 errors are far from Gaussian (heavy tails, an F-type
        distribution of ``|δH|²``): the Gaussian with this covariance is only an
        approximation there.
        """
        if self.method != "H1":
            raise ValueError(
                f"method: error statistics are implemented for 'H1' only; this estimate is "
                f"{self.method!r}"
            )
        gvv = np.einsum("koo->ko", self.Gyy).real * (1.0 - self.coherence)
        scale = self._raw_ratio()
        inv = np.linalg.inv(self.Gxx)
        d = self.n_effective - (self.H.shape[2] if corrected else 0)
        if d <= 0:
            raise ValueError(
                f"n_effective = {self.n_effective:g} must exceed n_in = {self.H.shape[2]} for "
                "the corrected error statistics (use corrected=False for the textbook form)"
            )
        return (gvv * scale / d)[:, :, None, None] * np.conj(inv)[:, None, :, :]

    def std(self, *, corrected: bool = True) -> np.ndarray:
        """Standard deviation of the H1 errors, ``σ_oi = √(E|δH_oi|²)``.

        ``σ_oi² = G_vv,o [G_xx⁻¹]_ii / d``, ``d = n_d − n_in`` (``corrected``, default)
        or the textbook ``d = n_d``: the diagonal of :meth:`row_covariance` (same
        approximations: first order, large ``n_d``, Gaussian; with few averages
        the H1 errors are far from Gaussian). For circular complex Gaussian errors
        ``|δH|²/σ²`` is Exp(1), so the median of ``|δH|/σ`` is ``√ln 2 ≈ 0.833``.

        Returns
        -------
        ndarray, shape (n_freq, n_out, n_in), float
            In the units of ``H``.

        Raises
        ------
        ValueError
            If ``method`` is not ``"H1"``, or if ``corrected`` and ``n_effective <= n_in``.
        """
        cov = self.row_covariance(corrected=corrected)
        return np.sqrt(np.maximum(np.einsum("koii->koi", cov).real, 0.0))

    def _raw_ratio(self) -> float:
        """``Σw_y² / Σw_x²``: G_vv/G_xx in the estimator's raw scaling (1 if unrecorded)."""
        if None in (self.window_force, self.window_response, self.fs, self.nperseg):
            return 1.0
        wx = win.window(self.window_force, self.nperseg, self.fs)
        wy = win.window(self.window_response, self.nperseg, self.fs)
        return float(np.sum(wy**2) / np.sum(wx**2))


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
    kind: str = "receptance",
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
    kind : {"receptance", "mobility", "accelerance"}
        What the responses are (displacement, velocity, acceleration): recorded in the
        estimate, ``H`` is not converted.

    Returns
    -------
    FRFEstimate
        With the windows, ``fs``, ``nperseg``, ``overlap``, ``kind`` and the effective
        number of averages ``n_effective`` recorded; on the lines ``k fs/nperseg``,
        ``k = 1 … nperseg//2`` (0 Hz dropped: all > 0).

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
    kind = v.choice("kind", kind, v.KINDS)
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
    n_eff = win.effective_averages(
        (np.tile(wx, cyc), np.tile(wy, cyc)), step, n_avg // x.shape[0], x.shape[0]
    )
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
        fs=fs,
        nperseg=seg_len,
        overlap=float(overlap),
        window_force=wx_spec,
        window_response=wy_spec,
        n_effective=float(n_eff),
        kind=kind,
        cyclic=cyc,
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
