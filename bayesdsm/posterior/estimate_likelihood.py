"""Likelihood of an H1 :class:`~bayesdsm.testsim.FRFEstimate`: row covariance, lines, bias.

What the estimate knows enters in three ways.

- **The error covariance of the whole matrix.** :func:`error_covariance` gives
  ``E[δH_oj conj(δH_pl)] = G_vv,op conj([G_xx⁻¹]_jl)/d`` per line, with the full
  residual cross-spectrum ``G_vv = G_yy − G_yx G_xx⁻¹ G_yxᴴ`` between outputs (its
  diagonal blocks ``o = p`` are ``FRFEstimate.row_covariance``). The residual of all
  ``n_out × n_in`` elements (not reduced to symmetric pairs) is whitened per line by
  the inverse Cholesky factor of that ``n_out·n_in`` square covariance
  (:class:`bayesdsm.model.noise_model.PerLine`). Converted to receptance by
  ``|ω|^{−2p}`` per line (the factor ``(jω)^{−p}`` is common to a line's elements).
  The outputs' errors are **not** independent on a random test: the leaked transient
  response is one structural response seen by every sensor, so near the resonances the
  errors of different rows correlate by 0.8–0.98 (seed 4-dof, Hann, 31 averages, 0.1 %
  sensor noise; 0.3 below the median |H|). Whitened row by row, as if independent,
  the 90 % intervals of C covered 0.77 at the mode (24 seeds; standardised errors
  ``(Ĉ − C)/sd`` of spread 1.27) with median ``max|Ĉ − C|`` 0.069 N s/m; whitened with
  the full covariance, 0.93 (spread 0.91, mean −0.09) and 0.0124 N s/m (DSM
  regression 0.21). The whitened errors about the kernel-smoothed truth then have
  variance 1.00–1.04 and cross-row correlations ≤ 0.05.
- **The correlation between neighbouring lines.** A window correlates the DFT bins of
  the noise and of the force: for white signals ``c_k = Σ w_n² e^{−j2πkn/N} / Σ w_n²``
  (Hann: ``c_1 = −2/3``, ``c_2 = 1/6``), so the H1 errors of lines ``k`` apart
  correlate by about ``ρ_k = c_k^{(y)} conj(c_k^{(x)})`` (Hann: 4/9 and 1/36). Measured on
  simulated random tests (Hann, 50 % overlap, 10 seeds, lines far from the resonances):
  ρ_1 = 0.34–0.38, ρ_2 = 0.007–0.032 (``studies/estimator_aware.py``). The lines are *thinned*
  (every ``step``-th kept, :func:`line_step`), not modelled by a banded whitening:
  with Hann every second line is kept, and then the remaining correlation is
  ``|ρ_2| ≈ 0.03``. For a quantity smooth over a few lines the discarded lines carry
  little: the long-run variance of the full set is ``(1 + 2Σρ_k)/F ≈ 1.94/F`` against
  ``2.06/F`` for the thinned set.
- **The window's bias.** For a stationary force with a spectrum flat over the window's
  kernel, ``G_yx(f) = ∫ H(f − ν) G_xx |W(ν)|² dν`` and ``G_xx,w = G_xx ∫|W|²``, so
  ``E Ĥ1(f) ≈ ∫ H(f − ν)|W(ν)|² dν / ∫|W|²``: the model FRF seen through the window's
  power kernel (:func:`window_kernel`; ``W`` the DFT of the sampled window). The model
  is the exact convolution of its pole–residue form with the Hann kernel
  (:func:`hann_pole_factors`; the sampled kernel :func:`window_kernel` on sub-bin offsets
  is the fallback for the polynomial model). Applied for the Hann window on both
  channels; other windows get no bias model. Measured gain with 1 Hz lines (about 0.7
  lines per half-power bandwidth at the first mode): median ``max|Ĉ − C|`` 0.080 against
  0.595 N s/m without it.

- **An impact test** (exponential response window ``e^{−t/τ}``; the model is evaluated at
  ``s = 1/τ + jω``). Its systematic error is not modelled: record truncation is exact per
  pole (each residue times ``1 − e^{(λ − 1/τ)T}``, tested in
  ``tests/test_impact_truncation.py``) but below 1e-13 of the peak on the realistic
  suite (median; T = 4 s, τ = T/5), and the 1e-4 peak error there is aliasing through
  the simulator's decimation filter. What the estimate's statistics missed was the
  **lines' correlation**: the windowed response noise correlates lines ``k`` apart by
  ``≈ 1/(1 + jπkτ/T)`` (0.37 at 4 lines), which the random-test formula put at 0.14.
  It is modelled (:class:`LineCorrelation`, whitening across lines), and the noise
  spectrum, estimated from a few hits per line, is averaged over neighbouring lines
  (:data:`SMOOTH_LINES`). Measured on the suite's 40 impact datasets (Laplace), 90 %
  coverage of C and median ``max|Ĉ − C|``: ``identify(estimate)`` 0.696 and 5.17e-3 N s/m
  before, 0.858 and 3.15e-3 after; the oracle (the same path, expected statistics)
  0.879 and 3.00e-3 (before: per-line std on H, 0.588 and 3.86e-3); DSM 3.30e-2.

The covariance's scale ``s`` is sampled (``noise_scale``, flat prior on ``log s``) when
:func:`bayesdsm.identify` is given an estimate (``noise=None``); measured ``s`` 0.93–1.02.

- **The estimated noise spectrum.** ``G_vv`` is estimated from the same averages,
  with ``ν = n_eff − n_in`` complex degrees of freedom (a complex Wishart), so with few
  averages the whitened errors are heavy-tailed (``|δH|²/σ²`` F-distributed) and lines
  whose ``Ĝ_vv`` came out low dominate a Gaussian fit: the Gaussian with this
  covariance is then only an approximation. Given ``ν`` (recorded by the
  estimate), the likelihood is the complex **matrix-t** that marginalises the unknown
  ``G_vv`` (:meth:`EstimateLikelihood._matrix_t`); its mode is found by EM from the
  Gaussian's (:func:`t_mode`). Measured on the realistic suite's random tests with 8
  averages (``ν ≈ 4.6``, 3-dof chains, 5 datasets): median ``max|Ĉ − C|`` 0.066 with
  the Gaussian, 0.036 with the matrix-t, 0.023 for the oracle given the expected
  covariance; with 31 averages (the demo) the two agree. **Not enabled in
  ``identify``** (``from_measurement(..., matrix_t=True)`` builds it): on the suite's 40
  random and burst datasets (Laplace at the mode) it was as accurate as the oracle
  (median ratio 0.98 against 0.99 for the Gaussian; burst 1.00 against 1.19), but its
  EM-curvature intervals covered 0.775 against the Gaussian's 0.817, and with the
  sampler one CI test took 45 s against 20 s.

Approximations: first order in the noise; the matrix-t treats the rows' noise spectrum
as the only estimated part (``G_xx`` of the line is the one the errors are conditional
on) and its prior as the non-informative one; overlapped segments enter through
``n_eff``. The UFSC hammer test used 3 averages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._linalg import inv
from ..model import damping
from ..model.forward import FRFModel, Misfit
from ..model.layout import Layout
from ..model.noise_model import PerLine, loglik
from ..testsim import windows as win
from .likelihood import FRFLikelihood, per_chunk

__all__ = [
    "EstimateLikelihood",
    "error_covariance",
    "window_kernel",
    "line_correlation",
    "line_step",
    "bias_kernel",
    "hann_pole_factors",
    "LineCorrelation",
    "from_measurement",
    "check_estimate",
    "t_mode",
]

_LOG_PI = np.log(np.pi)
#: Largest correlation left between kept lines by :func:`line_step`.
LINE_RHO_MAX = 0.05
#: Largest share of an exponentially windowed noise's power beyond the record ``T/k``
#: that lines ``k`` bins apart sample (:func:`line_step`).
LINE_TAIL_MAX = 0.05
#: Kernel samples per line spacing and half-width in lines of :func:`window_kernel`.
NFINE, HALF_BINS = 3, 3


def _dtft(w: np.ndarray, k: np.ndarray) -> np.ndarray:
    """``Σ_n w_n e^{−j2πkn/N}`` at (fractional) bins ``k``."""
    n = np.arange(w.size)
    return np.exp(-2j * np.pi * np.outer(k, n) / w.size) @ w


def window_kernel(
    window: object, nperseg: int, fs: float, *, nfine: int = NFINE, half_bins: int = HALF_BINS
) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``ν`` (Hz) and weights of the window's power kernel ``|W(ν)|²``.

    ``W(ν) = Σ_n w_n e^{−j2πνn/fs}`` for the sampled window of ``nperseg`` samples;
    ``E Ĥ1(f) ≈ Σ_i K_i H(f − ν_i)`` for a force spectrum flat over the kernel.

    Parameters
    ----------
    window : window spec
        As :func:`bayesdsm.testsim.windows.window`.
    nperseg : int
        Samples per segment.
    fs : float
        Sampling rate (Hz).
    nfine : int
        Samples per line spacing ``Δf = fs/nperseg`` (the trapezoid rule on a pole at
        distance ``d`` from the real axis errs by ~``exp(−2π d·nfine/Δf)``: 8e-5 for
        ``nfine = 3`` with one line per half-power bandwidth).
    half_bins : int
        Half-width in lines (Hann: the power beyond ±3 lines is ~1e-4 of the total).

    Returns
    -------
    nu, K : ndarray, shape (2·half_bins·nfine + 1,)
        ``K`` sums to 1.
    """
    w = win.window(window, nperseg, fs)
    k = np.arange(-half_bins * nfine, half_bins * nfine + 1) / nfine
    K = np.abs(_dtft(w, k)) ** 2
    return k * fs / nperseg, K / K.sum()


def line_correlation(
    window_force: object, window_response: object, nperseg: int, fs: float, lags
) -> np.ndarray:
    """Approximate correlation ``ρ_k`` of the H1 errors of lines ``k`` apart (white signals).

    ``ρ_k = c_k^{(y)} conj(c_k^{(x)})``, ``c_k = Σ w_n² e^{−j2πkn/N} / Σ w_n²`` of the
    response and force windows. Returns an array of the shape of ``lags``.

    An exponential response window marks a transient (impact) test: the force is a
    pulse, deterministic with a spectrum smooth over the lines, so only the response
    noise's window correlates the errors, ``ρ_k = c_k^{(y)}`` (:class:`LineCorrelation`).
    """
    if _exponential(window_response):
        w2 = win.window(window_response, nperseg, fs) ** 2
        lag = np.asarray(lags, dtype=float)
        return (_dtft(w2, lag.ravel()) / w2.sum()).reshape(lag.shape)
    out = []
    for spec in (window_response, window_force):
        w2 = win.window(spec, nperseg, fs) ** 2
        out.append(_dtft(w2, np.asarray(lags, dtype=float).ravel()) / w2.sum())
    return (out[0] * np.conj(out[1])).reshape(np.shape(lags))


def line_step(est, rho_max: float = LINE_RHO_MAX) -> int:
    """Smallest line step whose kept lines correlate by at most ``rho_max`` (1 to 8).

    Unrecorded windows (``None``) are taken as uncorrelated lines (step 1). Lines
    already ``b`` DFT bins apart (an estimate kept on every ``b``-th line) are lags
    ``b, 2b, …`` of the window's correlation.

    An exponential response window ``e^{−t/τ}``: the lines' correlation is modelled
    (:class:`LineCorrelation`; thinning to uncorrelated lines would need lags of
    ``≈ 6T/τ`` bins, wider than a windowed resonance). Lines ``k`` bins apart sample the
    spectrum of a record ``T/k`` long, and the windowed noise's power beyond ``T/k`` is
    ``e^{−2T/(kτ)}`` of its total: the largest step with that at most
    :data:`LINE_TAIL_MAX` (``τ = T/5``: 3 bins) drops little, and keeps the cost of the
    lines' whitening down.
    """
    if None in (est.window_force, est.window_response, est.nperseg, est.fs):
        return 1
    bins = 1
    if est.freqs.size > 1:
        bins = max(1, int(round(np.min(np.diff(est.freqs)) * est.nperseg / est.fs)))
    if _exponential(est.window_response):
        T, tau = est.nperseg / est.fs, float(win.parse(est.window_response)[1])
        k_max = 2.0 * T / (tau * np.log(1.0 / LINE_TAIL_MAX))
        return int(min(8, max(1, k_max // bins)))
    lags = np.arange(1, 9)
    rho = np.abs(
        line_correlation(est.window_force, est.window_response, est.nperseg, est.fs, bins * lags)
    )
    for s in lags:
        if np.all(rho[s - 1 :: s] <= rho_max):
            return int(s)
    return int(lags[-1])


def bias_kernel(est) -> tuple[np.ndarray, np.ndarray, float] | LineCorrelation | None:
    """The window model of an estimate: the Hann bias kernel, the impact lines' correlation, or None.

    Hann on both channels: ``(nu, weights, T)``, :func:`window_kernel` and the record
    length ``T = nperseg/fs`` (s). An exponential response window (an impact test, with
    ``fs`` and ``nperseg`` recorded): its :class:`LineCorrelation`. Else ``None``.
    """
    if est.nperseg is None or est.fs is None:
        return None
    if _exponential(est.window_response):
        return LineCorrelation(est.window_response, int(est.nperseg), float(est.fs))
    if est.window_force != "hann" or est.window_response != "hann":
        return None
    return (*window_kernel("hann", est.nperseg, est.fs), est.nperseg / est.fs)


def _exponential(spec: object) -> bool:
    return spec is not None and win.parse(spec)[0] == "exponential"


#: Floor on the eigenvalues of the lines' correlation matrix (relative to its largest).
#: Its small eigenvalues are the late part of the record, where the windowed noise has
#: ``e^{−2t/τ}`` of its power: whitening amplifies any model error there (the hit's
#: neglected phase ``e^{−jωt_hit}``, the decimator's aliasing) by up to ``1/√floor``.
#: Measured on the realistic suite's 40 impact datasets (Laplace): with 1e-6 the fitted
#: noise scale was 1.6–3.3 (3 datasets), median ``max|Ĉ − C|`` 3.96e-3 N s/m, coverage
#: 0.858 (oracle 3.29e-3, 0.921); with 0.1, 3.15e-3 and 0.858 (oracle 3.00e-3, 0.879).
#: The hit time known (``t_hit = 17/fs``, not recorded by an estimate): scale 1.1,
#: 3.17e-3 and 0.821 (oracle 0.838), the aliasing bias then uncovered.
LINE_FLOOR = 0.1


@dataclass(frozen=True)
class LineCorrelation:
    """Correlation between the lines of an impact test's H1 errors, from its response window.

    The errors of a transient test are the DFT of the windowed response noise over the
    (deterministic) force spectrum: for white noise, lines ``k`` apart correlate by
    ``ρ_k = Σ w_n² e^{−j2πkn/N} / Σ w_n²`` (:func:`line_correlation`). For
    ``w = e^{−t/τ}``, ``ρ_k ≈ 1/(1 + jπkτ/T)``: with :func:`bayesdsm.testsim.acquire`'s
    default ``τ = T/5``, ``|ρ_k|`` = 0.85, 0.37 and 0.19 at 1, 4 and 8 lines; measured
    on the realistic suite's impact tests (24 realisations, lines 4 apart): 0.36–0.47.
    Treated as independent, such lines made the 90 % intervals of C cover 0.49–0.71
    (three datasets, 12 realisations each, the true per-line std given), against
    0.85–0.97 on lines 32 apart. The force's phase ``e^{−jωt_hit}`` across lines is
    neglected (an estimate does not record the hit time; ``t_hit ≪ T``): the
    correlation's small eigenvalues are floored at :data:`LINE_FLOOR` so that this and
    other errors late in the record are not amplified.

    Parameters
    ----------
    window : window spec
        The response window, ``("exponential", τ)``.
    nperseg : int
        Samples per record.
    fs : float
        Sampling rate (Hz).
    """

    window: object
    nperseg: int
    fs: float

    def matrix(self, freqs: np.ndarray) -> np.ndarray:
        """The Hermitian correlation ``R_kl = ρ_{b_k − b_l}`` of lines ``freqs`` (Hz): (F, F).

        ``b = f·nperseg/fs`` the lines' DFT bins; eigenvalues floored at
        :data:`LINE_FLOOR` of the largest.
        """
        b = np.rint(np.asarray(freqs, dtype=float) * self.nperseg / self.fs).astype(int)
        lags = np.arange(int(b.max() - b.min()) + 1)
        rho = line_correlation(None, self.window, self.nperseg, self.fs, lags)
        d = b[:, None] - b[None, :]
        R = np.where(d >= 0, rho[np.abs(d)], np.conj(rho[np.abs(d)]))
        lam, V = np.linalg.eigh(0.5 * (R + np.conj(R.T)))
        lam = np.maximum(lam, LINE_FLOOR * lam[-1])
        R = (V * lam) @ np.conj(V.T)
        dR = np.sqrt(np.diagonal(R).real)
        return R / (dR[:, None] * dR[None, :])


#: EM of the matrix-t mode (:func:`t_mode`) stops when no parameter moves by more than
#: this fraction of its Laplace standard deviation.
EM_TOL = 0.02
#: Floor on the outputs' noise correlation's eigenvalues (relative to its largest):
#: noise-free records leave ``G_vv`` of rank one at a resonance (the leaked transient).
CORR_FLOOR = 1e-6


def error_covariance(est, *, corrected: bool = True, smooth: int | None = None) -> np.ndarray:
    """Covariance of the H1 errors of all elements of each line, correlated across rows.

    ``E[δH_oj conj(δH_pl)] = G_vv,op conj([G_xx⁻¹]_jl)/d``: the rows' noise spectra and
    ``d`` as ``FRFEstimate.row_covariance`` (whose blocks ``o = p`` these are, exactly),
    the outputs' correlation ``R_op = G_vv,op/√(G_vv,oo G_vv,pp)`` from the residual
    cross-spectrum ``G_vv = G_yy − G_yx G_xx⁻¹ G_yxᴴ`` (Pintelon & Schoukens, System
    Identification, §2.7: ``Cov vec Ĥ = conj(G_xx⁻¹) ⊗ G_vv / d``). The eigenvalues of
    ``R`` are floored at :data:`CORR_FLOOR` of the largest.

    An impact test (exponential response window) estimates ``G_vv`` of every line from
    a few hits (``ν = n_d − n_in`` complex dof: 6–21 on the realistic suite), but its
    response noise has no leakage and a spectrum smooth in frequency: ``G_vv`` and the
    rows' noise levels are then averaged over ``±smooth`` neighbouring lines
    (:data:`SMOOTH_LINES`), ``G_xx`` (the hits, known) is kept per line. The spectrum
    must be smooth on that scale (no leakage; a mains line would be spread over it).

    Parameters
    ----------
    est : FRFEstimate
        An H1 estimate (``Gxx``, ``Gyx``, ``Gyy`` recorded).
    corrected : bool
        As ``FRFEstimate.row_covariance``.
    smooth : int, optional
        Half-width in lines of the moving average of the noise spectrum; default
        :data:`SMOOTH_LINES` for an exponential response window, else 0 (none).

    Returns
    -------
    ndarray, shape (n_freq, n_out, n_in, n_out, n_in), complex
        Hermitian positive definite per line as an ``(n_out·n_in)`` square matrix, in
        (units of H)².
    """
    rows = est.row_covariance(corrected=corrected)  # (F, o, j, l)
    inv_x = np.linalg.inv(est.Gxx)
    gvv = est.Gyy - est.Gyx @ inv_x @ np.conj(np.swapaxes(est.Gyx, -1, -2))
    gvv = 0.5 * (gvv + np.conj(np.swapaxes(gvv, -1, -2)))
    half = (SMOOTH_LINES if _exponential(est.window_response) else 0) if smooth is None else smooth
    gvv = _moving_average(gvv, int(half))
    d = np.sqrt(np.maximum(np.einsum("koo->ko", gvv).real, np.finfo(float).tiny))
    R = gvv / (d[:, :, None] * d[:, None, :])
    lam, V = np.linalg.eigh(R)
    lam = np.maximum(lam, CORR_FLOOR * lam[:, -1:])
    R = np.einsum("kab,kb,kcb->kac", V, lam, np.conj(V))
    dR = np.sqrt(np.einsum("koo->ko", R).real)
    R = R / (dR[:, :, None] * dR[:, None, :])
    # a_o = G_vv,o·scale/d of the row formula: rows[k, o] = a_o conj(G_xx⁻¹)
    a = _moving_average(rows[:, :, 0, 0].real / inv_x[:, None, 0, 0].real, int(half))
    amp = np.sqrt(np.maximum(a, 0.0))
    scale = R * (amp[:, :, None] * amp[:, None, :])  # (F, o, p)
    return scale[:, :, None, :, None] * np.conj(inv_x)[:, None, :, None, :]


#: Half-width in lines of the noise spectrum's moving average for impact estimates
#: (:func:`error_covariance`). Measured on the realistic suite's 40 impact datasets
#: (lines 4 DFT bins apart, white sensor noise, Laplace, :data:`LINE_FLOOR` 1e-6 then):
#: 90 % coverage of C 0.68
#: without it, 0.81, 0.86 and 0.88 with ±8, ±16 and ±24 lines (median ``max|Ĉ − C|``
#: 5.4, 4.1, 4.0 and 3.7e-3 N s/m). White noise favours the widest; a measured noise
#: spectrum is not flat, so the middle one.
SMOOTH_LINES = 16


def _moving_average(x: np.ndarray, half: int) -> np.ndarray:
    """Mean over lines ``k − half … k + half`` (fewer at the ends) along axis 0."""
    if half <= 0 or x.shape[0] < 2:
        return x
    c = np.concatenate([np.zeros((1, *x.shape[1:]), dtype=x.dtype), np.cumsum(x, axis=0)])
    k = np.arange(x.shape[0])
    lo, hi = np.maximum(k - half, 0), np.minimum(k + half + 1, x.shape[0])
    n = (hi - lo).reshape(-1, *(1,) * (x.ndim - 1))
    return (c[hi] - c[lo]) / n


def _full(cov: np.ndarray) -> np.ndarray:
    """``(F, m, m)`` of a row-block ``(F, o, j, l)``, full ``(F, o, j, p, l)`` or square covariance."""
    if cov.ndim == 3:
        return cov
    if cov.ndim == 5:
        F, o, j = cov.shape[:3]
        return cov.reshape(F, o * j, o * j)
    F, o, j, _ = cov.shape
    out = np.zeros((F, o * j, o * j), dtype=complex)
    for r in range(o):
        out[:, r * j : (r + 1) * j, r * j : (r + 1) * j] = cov[:, r]
    return out


class EstimateLikelihood(Misfit):
    """Complex Gaussian (or matrix-t) likelihood of all elements, rows correlated, with the priors.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n_out, n_in), complex
        Measured receptance (``n_out = n_in = n``).
    w : ndarray, shape (n_freq,)
        Circular frequencies (rad/s).
    cov : ndarray, shape (n_freq, n_out, n_in, n_out, n_in) or (n_freq, n_out, n_in, n_in), complex
        ``E[δH_oj conj(δH_pl)]`` of the receptance errors (:func:`error_covariance`),
        Hermitian positive definite per line; or the row blocks ``E[δH_oj conj(δH_ol)]``
        alone (rows independent). Multiplied by ``s²`` when the layout samples ``log s``.
    layout : Layout
        Blocks ``K``, ``M`` and the damping blocks (and ``log s``).
    psd_lines : ndarray
        Circular frequencies on which ``L(ω)`` must be PSD (as :class:`FRFLikelihood`).
    kernel : (nu, weights, record_s), LineCorrelation or None
        The window model (:func:`bias_kernel`). The Hann window's power kernel: offsets
        (Hz) and weights (:func:`window_kernel`) and the record length
        ``T = nperseg/fs`` (s); the model is then ``∫K(ν) H(ω − 2πν) dν``, exact in the
        pole–residue form (:func:`hann_pole_factors`), its Jacobian by central
        differences. A :class:`LineCorrelation` (an impact test): the errors of
        different lines correlate by ``R`` (``F × F``), the covariance of all lines is
        ``D (R ⊗ I_m) Dᴴ`` with ``D`` the per-line Cholesky factors, whitened by
        ``L_R⁻¹ ⊗ I`` after them (Jacobian by central differences). ``None``: neither.
        The lines must lie on the grid ``k/T``.
    dof : float, optional
        ``ν = n_eff − n_in``, the complex degrees of freedom of the estimated noise
        spectrum (floored at ``n_out``): the likelihood is then the complex matrix-t
        (:meth:`_matrix_t`); ``None``: the covariance is known (Gaussian).

    Notes
    -----
    ``log p = Σ_k [−m log π − log det Σ_k − e_kᴴ Σ_k⁻¹ e_k]`` (``e_k`` the ``m = n_out·n_in``
    elements of line ``k``, row-major); the whitening is ``√2 L_k⁻¹`` with
    ``Σ_k = L_k L_kᴴ``, so ``½‖r‖²`` is the misfit. Priors as
    :class:`FRFLikelihood` (the same :meth:`feasible`): flat, ``M`` positive definite,
    ``L(ω)`` PSD on ``psd_lines``; flat on ``log s``.
    """

    feasible = FRFLikelihood.feasible  # the same priors, M PD and L PSD on psd_lines

    def __init__(
        self, H, w, cov, layout: Layout, psd_lines, kernel=None, dof: float | None = None,
        decay: float = 0.0,
    ):  # fmt: skip
        F, n_out, n_in = H.shape
        m = n_out * n_in
        self.cov = _full(cov)
        self.dof = None if dof is None else max(float(dof), float(n_out))
        chol = np.linalg.cholesky(self.cov)  # (F, m, m), lower
        self.root = np.sqrt(2.0) * inv(chol)  # (F, m, m)
        factor = self.root
        self.kernel = kernel
        lines = kernel if isinstance(kernel, LineCorrelation) else None
        self.hann = None if lines is not None else kernel
        self.mix, log_r = None, np.zeros(F)
        if lines is not None:
            chol_r = np.linalg.cholesky(lines.matrix(w / (2 * np.pi)))
            self.mix = inv(chol_r)  # (F, F), lower: lines whitened after the elements
            log_r = m * 2.0 * np.log(np.abs(np.diagonal(chol_r)))
        if self.hann is not None and decay:
            raise ValueError("an exponential response window and the Hann bias kernel together")
        if self.hann is None:
            # an exponential response window (``decay = 1/τ``): the model at s = 1/τ + jω
            model = FRFModel(layout, w, decay, elements="all")
        else:
            nu, self.weights, self.record_s = kernel
            self.fine = FRFModel(layout, (w[:, None] - 2 * np.pi * nu[None, :]).ravel(), elements="all")
            model = FRFModel(layout, w, elements="all")
        super().__init__(model, H.reshape(F, m), PerLine(factor))
        self.H, self.w, self.layout = H, w, layout
        self.n_el = m
        logdet = 2.0 * np.sum(np.log(np.abs(np.einsum("kjj->kj", chol))), axis=1)
        self.log_norm = -(m * _LOG_PI + logdet + log_r)
        self.misfit0 = np.zeros(F)
        self.n_obs = H.size
        self.damping = damping.of_blocks(layout.blocks)
        self.psd_lines = np.asarray(psd_lines, dtype=float)

    # --- the model ------------------------------------------------------------------
    def model_frf(self, mats: dict) -> np.ndarray:
        """Model receptance seen by the estimator: (W, n_freq, n·n), row-major elements."""
        if self.hann is None:
            return self.model.receptance(mats)
        return _smoothed(self.w, self.hann, mats, self.fine, self.record_s)

    def whitened(self, mats: dict) -> np.ndarray:
        """Whitened complex residual (W, n_freq, m): ``√2 L_k⁻¹ e_k`` line by line.

        With :class:`LineCorrelation`, then mixed across lines by ``L_R⁻¹``.
        """
        F, n_out, n_in = self.H.shape
        e = (self.model_frf(mats) - self.data[None]).reshape(-1, F, n_out * n_in, 1)
        e = np.matmul(self.root[None], e)[..., 0]
        return e if self.mix is None else np.matmul(self.mix, e)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Whitened real residuals (W, 2·n_freq·m), line after line (real, then imaginary)."""
        e = self.whitened(self.layout.unpack(np.atleast_2d(theta)))
        return np.concatenate([e.real, e.imag], axis=-1).reshape(e.shape[0], -1)

    def normal_equations(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``JᵀJ`` and ``Jᵀr`` at one set.

        Without the Hann kernel: the engine's analytic per-line Jacobian
        (``∂H = −H ∂S H``, whitened by the row factors; with the lines' correlation,
        then mixed across lines like the residual). With the kernel: central
        differences of :meth:`residuals`, all ``2·n_par + 1`` sets in one batch (step
        ``1e-6`` of each parameter's block scale).
        """
        if self.hann is None and self.mix is None:
            return super().normal_equations(theta)
        if self.hann is None:
            G, e = self._whitened(theta)  # (F, m, T), (F, m): per line
            F, m = e.shape
            J = (self.model.phi[:, None, :, None] * G[:, :, None, :]).reshape(F, -1)
            J = (self.mix @ J).reshape(F * m, -1)  # complex, columns as normal_equations'
            e = (self.mix @ e).ravel()
            Jh = np.conj(J.T)
            return (Jh @ J).real, (Jh @ e).real
        theta = np.atleast_2d(theta)[0]
        P = self.layout.n_par - int(self.layout.log_scale)
        h = 1e-6 * self.layout.block_scale(theta)[:P]
        sets = np.repeat(theta[None], 2 * P + 1, axis=0)
        idx = np.arange(P)
        sets[1 + idx, idx] += h
        sets[1 + P + idx, idx] -= h
        r = self.residuals(sets)
        Jt = (r[1 : 1 + P] - r[1 + P :]) / (2 * h[:, None])  # (P, N): Jᵀ
        return np.einsum("pn,qn->pq", Jt, Jt), Jt @ r[0]

    # --- the posterior ----------------------------------------------------------------
    def pointwise(self, theta: np.ndarray) -> np.ndarray:
        """Log-likelihood per line (W, n_freq); ``-inf`` rows where the prior is zero."""
        theta = np.atleast_2d(theta)
        mats = self.layout.unpack(theta)
        ok = self.feasible(mats)
        out = np.full((theta.shape[0], self.w.size), -np.inf)
        if not ok.any():
            return out
        sub = {k: val[ok] for k, val in mats.items()}

        def misfit(part, rows):
            e = self.whitened(part)
            return 0.5 * np.sum(e.real**2 + e.imag**2, axis=-1)

        log_s = sub["log_scale"][:, None] if self.layout.log_scale else None
        if self.dof is not None:
            out[ok] = self._matrix_t(sub, log_s)
            return out
        q = per_chunk(sub, self.w.size, misfit, np.inf)
        out[ok] = loglik(self.log_norm, q, self.n_el, log_s)
        return out

    def _matrix_t(self, mats: dict, log_s) -> np.ndarray:
        """Complex matrix-t log-likelihood per line (W, n_freq), the noise spectrum marginalised.

        With ``Z_k`` the whitened ``n_out × n_in`` residual (``e_k`` through ``L_k⁻¹``,
        ``L_k`` the Cholesky factor of ``s²Σ_k``) and ``ν`` = :attr:`dof`::

            log p_k = log Γ̃_o(ν + n_in) − log Γ̃_o(ν) − m log(πν) − log det(s²Σ_k)
                      − (ν + n_in) log det(I + Z_k Z_kᴴ/ν)

        (``Γ̃_o`` the complex multivariate gamma function); ``ν → ∞`` gives the Gaussian.
        """
        from scipy.special import gammaln

        F, n_out, n_in = self.H.shape
        nu = self.dof
        i = np.arange(n_out)
        const = float(np.sum(gammaln(nu + n_in - i) - gammaln(nu - i))) - self.n_el * np.log(np.pi * nu)
        Z = self.whitened(mats).reshape(-1, F, n_out, n_in) / np.sqrt(2.0)
        G = np.matmul(Z, np.conj(np.swapaxes(Z, -1, -2)))
        ls = np.zeros((Z.shape[0], 1)) if log_s is None else log_s
        with np.errstate(over="ignore", invalid="ignore"):
            G = G * np.exp(-2.0 * ls)[..., None, None]
            _, logdet = np.linalg.slogdet(np.eye(n_out) + G / nu)
            ll = const + self.log_norm[None] + self.n_el * np.log(np.pi) - 2.0 * self.n_el * ls
            ll = ll - (nu + n_in) * logdet
        return np.where(np.isfinite(ll), ll, -np.inf)

    def reweighted(self, theta: np.ndarray) -> EstimateLikelihood:
        """The Gaussian likelihood whose mode is the next EM step of the matrix-t's.

        The matrix-t is a Gaussian whose row covariance is scaled per line by
        ``W_k⁻¹ = (νI + Z_k Z_kᴴ/s²)/(ν + n_in)`` at the current ``θ`` (``Z_k`` whitened at
        ``s = 1``); its covariance ``L_k (W_k⁻¹ ⊗ I) L_kᴴ``. Without :attr:`dof`: ``self``.
        """
        if self.dof is None:
            return self
        F, n_out, n_in = self.H.shape
        mats = self.layout.unpack(np.atleast_2d(theta))
        log_s = float(mats.pop("log_scale", np.zeros(1))[0])
        Z = self.whitened(mats)[0].reshape(F, n_out, n_in) / np.sqrt(2.0)
        G = Z @ np.conj(np.swapaxes(Z, -1, -2)) * np.exp(-2.0 * log_s)
        Winv = (self.dof * np.eye(n_out) + G) / (self.dof + n_in)
        Winv = 0.5 * (Winv + np.conj(np.swapaxes(Winv, -1, -2)))
        L = np.linalg.cholesky(self.cov)
        big = np.einsum("kop,jl->kojpl", Winv, np.eye(n_in)).reshape(F, self.n_el, self.n_el)
        cov = L @ big @ np.conj(np.swapaxes(L, -1, -2))
        cov = 0.5 * (cov + np.conj(np.swapaxes(cov, -1, -2)))
        return EstimateLikelihood(
            self.H, self.w, cov, self.layout, self.psd_lines, self.kernel, decay=self.model.sigma
        )

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """Log-posterior (up to a constant) of each parameter set: (W,)."""
        return self.pointwise(theta).sum(axis=-1)


def hann_pole_factors(lam: np.ndarray, w: np.ndarray, record_s: float | np.ndarray) -> np.ndarray:
    """Pole factors ``1/(jω − λ)`` seen through the Hann window's power kernel, exactly.

    ``∫ |W(ν)|² /(j2π(f − ν) − λ) dν / ∫|W|²`` is the transform of ``e^{λt}`` times the
    window's autocorrelation ``a(t)``: for ``w(t) = sin²(πt/T)`` on ``[0, T]``,
    ``a(t) = ¼[(T − t)(1 + ½ cos θt) + (3/(2θ)) sin θt]``, ``θ = 2π/T``, ``a(0) = 3T/8``,
    so with ``β = λ − jω``, ``I₀(b) = (e^{bT} − 1)/b`` and ``I₁(b) = (e^{bT} − 1 − bT)/b²``
    (``e^{±jθT} = 1``)::

        g = [I₁(β) + ¼(I₁(β + jθ) + I₁(β − jθ)) + (3/(4jθ))(I₀(β + jθ) − I₀(β − jθ))] / (3T/2)

    (continuous window and model; the sampled window differs by ~(f/fs)²).

    Parameters
    ----------
    lam : ndarray, shape (W, r), complex
        Poles (rad/s).
    w : ndarray, shape (n_freq,)
        rad/s.
    record_s : float or ndarray, shape (W,)
        ``T = nperseg/fs`` (s): one for all rows, or one per row.

    Returns
    -------
    ndarray, shape (W, n_freq, r), complex
    """
    T = np.broadcast_to(np.asarray(record_s, dtype=float), lam.shape[:1])[:, None, None]
    beta = lam[:, None, :] - 1j * w[None, :, None]  # (W, F, r)
    th = 2j * np.pi / T
    E1 = np.exp(lam[:, None, :] * T) * np.exp(-1j * w[None, :, None] * T) - 1.0
    X = E1 - beta * T
    ib, ip, im = 1.0 / beta, 1.0 / (beta + th), 1.0 / (beta - th)
    # I₁(β ± jθ) = (X ∓ 2πj)/(β ± jθ)²; (3/(4jθ))(I₀(β + jθ) − I₀(β − jθ)) = −(3/2) E1 ip im.
    g = X * ib * ib + 0.25 * ((X - 2j * np.pi) * ip * ip + (X + 2j * np.pi) * im * im)
    g -= 1.5 * E1 * ip * im
    return g / (1.5 * T)


def _smoothed(w, kernel, mats, fine: FRFModel, record_s: float) -> np.ndarray:
    """``∫ K(ν) H(ω − 2πν) dν`` of a batch: (W, n_freq, n·n).

    Pole–residue form ``H = Σ_r R_r/(jω − λ_r)``: the Hann kernel acts exactly on the
    scalar pole factors (:func:`hann_pole_factors`) before the residues are summed. The
    polynomial model, rigid-body and defective sets use the sampled kernel on the fine
    grid (a batched solve).
    """
    from ..modal.decomposition import pole_residue

    nu, K = kernel[:2]
    W, n = mats["K"].shape[0], mats["K"].shape[-1]
    if "L_coef" not in mats:
        try:
            pr = pole_residue(mats["M"], mats["K"], mats.get("C"), mats.get("D"))
        except np.linalg.LinAlgError:
            pr = None
        if pr is not None and pr.poles.shape[-1] == 2 * n and not np.any(pr.rigid):
            g = hann_pole_factors(pr.poles, w, record_s)
            R = (pr.left[:, :, :, None] * pr.right[:, :, None, :]).reshape(W, 2 * n, n * n)
            return np.matmul(g, R)
    H = fine.receptance(mats)  # (W, F·q, n·n)
    return np.einsum("wfqm,q->wfm", H.reshape(W, w.size, K.size, -1), K)


def check_estimate(theta, lik: EstimateLikelihood, theta_hat, H, freqs, sigma0, model: str):
    """The posterior predictive check (:func:`.adequacy.check`) on the estimate's errors.

    ``theta``: draws (..., n_par); ``sigma0``: the estimate's std (receptance), times the
    posterior mean of the sampled scale, judged as a given noise (not a relative level).
    With the bias kernel the data are corrected by the model's bias at the mode,
    ``H − (H_kernel(θ̂) − H(θ̂))``, so that the check's plain model sees the residual of
    the kernel model there.
    """
    from .adequacy import check

    layout = lik.layout
    mats = {k: a.reshape(-1, *a.shape[theta.ndim - 1 :]) for k, a in layout.unpack(theta).items()}
    log_s = mats.pop("log_scale", None)
    s = 1.0 if log_s is None else float(np.mean(np.exp(log_s)))
    point = layout.unpack(theta_hat)
    if lik.hann is not None:
        one = layout.unpack(theta_hat[None])
        bias = lik.model_frf(one)[0] - lik.model.receptance(one)[0]
        H = H - bias.reshape(H.shape)
    return check(H, freqs, sigma0 * s, mats, model, None, True, point, decay=lik.model.sigma)


def t_mode(lik: EstimateLikelihood, fit, theta_hat: np.ndarray, root: np.ndarray, n_iter: int = 8):
    """Mode and Laplace root of the matrix-t likelihood by EM from the Gaussian's mode.

    ``fit(lik, theta)`` returns ``(theta_hat, root)`` of a Gaussian likelihood started at
    ``theta``; each step fits :meth:`EstimateLikelihood.reweighted` (the scale ``s`` is
    re-estimated by each fit, the EM update of the t's scale). Stops when no parameter
    moves by more than :data:`EM_TOL` of its Laplace standard deviation. The root is the
    last weighted Gaussian's (the EM curvature). Without ``lik.dof``: the inputs,
    unchanged.
    """
    if lik.dof is None:
        return theta_hat, root
    for _ in range(n_iter):
        new, root = fit(lik.reweighted(theta_hat), theta_hat)
        sd = np.sqrt(np.maximum(np.einsum("ij,ij->i", root, root), 1e-300))
        step = np.max(np.abs(new - theta_hat) / sd)
        theta_hat = new
        if step < EM_TOL:
            break
    return theta_hat, root


def from_measurement(
    meas, layout: Layout, psd_lines, decay: float = 0.0, matrix_t: bool = False
) -> EstimateLikelihood | None:
    """The likelihood of a :class:`bayesdsm._prepare.Measurement` made from an FRFEstimate.

    ``None`` when the measurement carries no row covariance (plain H). ``decay = 1/τ``
    of a known exponential response window (0 for none): the model is evaluated at
    ``s = 1/τ + jω`` (``meas.receptance`` then being ``H(s)``, see
    :func:`bayesdsm.posterior.identify.identify`). ``matrix_t``: the matrix-t likelihood
    with ``meas.row_dof`` (not used by ``identify`` yet: see the module docstring), else
    the Gaussian.
    """
    if getattr(meas, "row_cov", None) is None:
        return None
    dof = getattr(meas, "row_dof", None) if matrix_t else None
    return EstimateLikelihood(
        meas.receptance, meas.omega, meas.row_cov, layout, psd_lines, meas.kernel, dof, decay
    )
