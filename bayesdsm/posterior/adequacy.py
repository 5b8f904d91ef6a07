"""Posterior predictive check of an identification: whether the model explains the data.

From the FRF likelihood's mode (K, M and the damping; for the DSM likelihood, which
samples the damping only, its posterior mean with K and M of the DSM fit) the
receptance ``Ĥ = (K − ω²M + jL(ω))⁻¹`` is synthesised on the lines and the residuals
standardised by the noise model the likelihood used, ``e = (H − Ĥ)/σ`` with ``σ`` the
given std, or ``s̄·|H|`` with ``s̄`` the posterior mean of ``noise_scale`` when the level
was estimated (receptance domain). Their mean ``|e|²`` per band (``N_BANDS`` bands of
equal line count) and element is ≈ 1 for an adequate model.

The model is called inadequate when one of these rules fails, each with its reason:

(a) *Estimated noise level* ``s̄ > NOISE_MAX`` (0.1, i.e. −20 dB). The random error of a
    usable FRF estimate is a few per cent (H1 with coherence 0.9 and 20 averages gives
    ``√((1−γ²)/(2nγ²)) ≈ 5 %``); a level of ``s`` means the model misses a fraction ``s``
    of ``|H|``, which is the size of the damping's share of H itself off resonance, so
    no damping estimate from such a fit is credible.
(b) *Misfit concentrated in a band or element.* Under the model ``2n·mean|e|²`` of ``n``
    complex residuals is ``χ²₂ₙ``; a band-element cell is flagged when its mean ``|e|²``
    exceeds the reference (1 for a given noise, the global mean for an estimated level)
    by more than both the ``χ²`` quantile at a Bonferroni-corrected false-alarm rate
    ``ALPHA/(bands·elements)`` (so that the check's false-alarm rate under the model is
    at most ``ALPHA`` = 1 %) and ``MISFIT_FLOOR`` (a factor 4): an error model that is
    not exactly the one assumed (H1 errors are neither exactly relative nor exactly
    absolute, the level drifts over the band) moves cell means by factors of order 1,
    which is not a model inadequacy; a missing mode or effect moves them by orders of
    magnitude. Not applied to the DSM likelihood (see :func:`check`). A cell must also
    have *smooth* residuals, lag-1 correlation along
    frequency ``ρ = Re Σ e_k ē_(k+1) / Σ|e_k|² > RHO_MIN`` (0.5): noise independent
    between lines has ``ρ ≈ 0`` (≈ 1/√n spread) whatever its variance profile, and a
    Hann-windowed H1 error has negative correlation between neighbouring lines, while
    a model error is a smooth function of frequency (``ρ → 1``). Without it, data with
    absolute noise fitted with the relative (estimated) error model fail on every
    element whose ``|H|`` falls far below its band average (the ratio is then the
    ratio of ``mean 1/|H|²``, independent of the noise level).
(c) *Non-passive damping.* The posterior mean's net damping (trace of ``L(ω)`` over the
    band) is not positive, or ``L(ω)`` has a negative eigenvalue at a band edge in more
    than ``NONPSD_PROB`` (95 %) of the draws: the data then exclude a passive viscous
    damping (the FRF likelihood's prior forbids both; the DSM likelihood's flat prior
    does not).
(d) *Incompleteness.* The limiting frequency of the dof set
    (:func:`bayesdsm.diagnostics.limiting_frequency`, the lowest anti-resonance of the
    smallest singular value of H, with the floor of the given noise, or of the estimated
    relative level capped at ``NOISE_MAX``, so that noise makes no dips) lies
    inside the band: there the reduced dynamic stiffness has a pole, which constant
    K, M cannot represent.
(e) *A response channel's gain* (``"leakage"`` error model only, see
    :data:`GAIN_ALPHA`): one output row's residual is proportional to the row's model,
    coherently over lines and inputs, beyond what independent errors give.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..diagnostics.detectors import limiting_frequency
from ..diagnostics.noise_estimate import noise_floor
from ..model import damping

__all__ = [
    "Adequacy",
    "check",
    "NOISE_MAX",
    "ALPHA",
    "MISFIT_FLOOR",
    "RHO_MIN",
    "NONPSD_PROB",
    "N_BANDS",
    "GAIN_ALPHA",
    "GAIN_MIN",
]

#: Largest credible estimated relative noise level (rule a).
NOISE_MAX = 0.1
#: False-alarm rate of rule (b) under the model, Bonferroni-corrected over cells.
ALPHA = 0.01
#: Smallest band-element misfit ratio called inadequate (rule b).
MISFIT_FLOOR = 4.0
#: Smallest lag-1 correlation of a failing cell's residuals along frequency (rule b).
RHO_MIN = 0.5
#: Rule (b) for an error model whose σ is fitted to the residuals (absolute, smooth,
#: mixture): a missed effect inflates σ by its share of the residual power, diluting its
#: own band's ratio (a frequency-dependent damping on the seed chain at 0.1 % range noise:
#: 3.9 against 4, while the known σ gives 37). Then a band-element cell also fails at a
#: ratio above ``FITTED_MISFIT`` with ``ρ > RHO_MIN``, when at least ``FITTED_CELLS`` cells
#: do. Under the model a cell of ≥ 8 lines exceeds 2 with p ≈ 2.5e-3 (χ²₁₆/8) and has
#: ``ρ > 0.5`` with p ≈ 0.04, so two such cells among ≤ 80 arise with p < 1e-4.
FITTED_MISFIT, FITTED_CELLS = 2.0, 2
#: Rule (d), for the ``"local"`` error model (σ² the local mean of the model's own
#: squared residuals): its σ follows any residual, so rule (b)'s ratio stays near 1 and
#: a systematic miss shows only as residuals correlated along frequency. The fit is
#: inadequate when more band-element cells have ``ρ > RHO_MIN`` than independent
#: residuals give with probability ``ALPHA`` (binomial, ``P(ρ > RHO_MIN)`` of a cell of
#: ``n`` lines taken as ``N(0, 1/n)``'s). Measured on the demo's H1 random test
#: (3 seeds): 0 of 80 upper-triangle cells without a miss; a 5 % gain error on one
#: channel 16–18 (C's largest error 0.79 against 0.10 N s/m, which rule (b) passed at
#: 1.66), 20 %: 23–24.
#: Rule (e), for the ``"leakage"`` error model (a plug-in ``σ`` that can absorb one row's
#: systematic residual into its ``σ_i`` or ``r_i``): per output row ``i`` the residual
#: is regressed on the row's model, ``ĝ_i = Σ Re(conj Ĥ_ij e_ij/σ_ij) / Σ |Ĥ_ij/σ_ij|²``
#: over lines and columns (a channel gain ``1 + γ`` leaves ``e_i ≈ γ Ĥ_i`` less what the
#: fit absorbs: coherent over every line and element of the row), and
#: ``t_i = ĝ_i √(2 Σ |Ĥ_ij/σ_ij|²)`` is ``N(0, 1)`` for errors independent between lines
#: and columns of std ``σ`` (a Hann window's negative correlation between neighbouring
#: lines and the fit's absorption of part of ``e`` make it smaller). A row fails at
#: ``|t_i| > z``, the two-sided, Bonferroni-corrected ``GAIN_ALPHA/n`` quantile, *and*
#: ``|ĝ_i| > GAIN_MIN``: the window's and leakage's bias, which the error model does not
#: describe, is systematic too and with ~10³ cells per row reaches ``|t|`` of 4–5 at
#: gains of 10⁻⁴. Measured (Laplace, 2026-12-21) on 126 clean leakage fits (the
#: realistic suite's 110 of 120 and 16 demo H1 tests): ``max_i |ĝ_i|`` at most 4.2e-4
#: (``|t|`` up to 4.7, on burst tests); a 5 % gain on any one channel of the demo's H1
#: test (2 set-ups × 8 seeds × 4 channels): ``ĝ`` 0.029–0.050 on its row, ``|t|`` 23–42.
#: ``GAIN_MIN`` is 5× the clean maximum and 14× below the smallest 5 % gain's.
GAIN_ALPHA, GAIN_MIN = 1e-3, 2e-3
#: Posterior probability of a non-PSD L(ω) that is called non-passive (rule c).
NONPSD_PROB = 0.95
#: Number of frequency bands of equal line count (fewer when there are < 8 lines each).
N_BANDS = 8
_MIN_LINES = 8


@dataclass(frozen=True, eq=False)
class Adequacy:
    """The model check of an :class:`~bayesdsm.Identification` (see module docstring).

    Attributes
    ----------
    adequate : bool
        No rule failed.
    reasons : tuple of str
        One sentence per failed rule, saying what to do.
    bands : ndarray, shape (n_band, 2)
        First and last line of each band (Hz).
    misfit : ndarray, shape (n_band, n, n)
        Mean ``|e|²`` of each band and element (≈ 1 for an adequate model).
    reference : float
        What ``misfit`` is compared with: 1 (noise given) or its global mean (estimated).
    rho : ndarray, shape (n_band, n, n)
        Lag-1 correlation of the standardised residuals along frequency per cell.
    threshold : float
        The ratio ``misfit/reference`` above which a cell fails (rule b).
    noise_level : float or None
        Posterior mean of the relative noise level when it was estimated (for another
        estimated error model, its median ``σ/|H|``: what rule (a) judged).
    limiting_frequency : float or None
        The dof set's limiting frequency (Hz), ``None`` when there is none.
    """

    adequate: bool
    reasons: tuple[str, ...]
    bands: np.ndarray
    misfit: np.ndarray
    rho: np.ndarray
    reference: float
    threshold: float
    noise_level: float | None
    limiting_frequency: float | None


def check(
    H: np.ndarray,
    freqs: np.ndarray,
    sigma: np.ndarray,
    mats: dict[str, np.ndarray],
    model: str,
    noise_level: float | None,
    noise_given: bool,
    point: dict[str, np.ndarray] | None = None,
    judge_misfit: bool = True,
    relative_level: float | None = None,
    decay: float = 0.0,
    fitted_sigma: bool = False,
    local_sigma: bool = False,
    row_gain: bool = False,
) -> Adequacy:
    """Posterior predictive check of the model ``mats`` against the receptance ``H``.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Measured receptance (m/N).
    freqs : ndarray, shape (n_freq,)
        Lines (Hz).
    sigma : ndarray, shape (n_freq, n, n)
        The likelihood's noise std (m/N), or ``|H|`` when the level is estimated.
    mats : dict of str to ndarray
        Posterior draws ``(n_draw, ...)`` of ``K``, ``M`` (``(n_draw, n, n)`` or one
        ``(n, n)`` matrix each) and of the damping blocks of ``model``.
    model : str
        Damping model.
    noise_level : float or None
        Posterior mean of ``noise_scale`` when estimated, else ``None``.
    noise_given : bool
        Whether ``sigma`` is the given noise (it then sets the singular values' floor).
    point : dict of str to ndarray, optional
        One parameter set (``K``, ``M``, damping, each ``(n, n)`` or ``(P, n, n)``) at
        which ``H`` is synthesised; default the posterior mean of ``mats``.
        :func:`bayesdsm.identify` passes the FRF likelihood's mode: the misfit of the
        best fit is what judges the model, and a short or unconverged chain's mean can
        sit off it where H is most sensitive (near resonances).
    judge_misfit : bool
        Apply rule (b). ``False`` for the DSM likelihood, which samples no K, M: its
        table is that of the DSM fit's K, M, whose resonances are shifted by the
        noise far more than an FRF fit's, so it is reported but not judged.
    relative_level : float, optional
        For an estimated error model other than the relative one (``sigma`` its
        estimate, passed as a given noise): its median ``σ/|H|``, which rule (a) judges
        in place of ``noise_level`` (for the relative model the two are the same).
    decay : float
        ``1/τ`` (1/s) of a known exponential window (viscous model only): ``H`` is then
        ``H(s)`` at ``s = decay + jω`` and the model is synthesised there,
        ``(s²M + sC + K)⁻¹``.
    fitted_sigma : bool
        ``sigma`` is a parametric error model fitted to these residuals: rule (b) also
        applies :data:`FITTED_MISFIT` (see there).
    local_sigma : bool
        ``sigma`` is the ``"local"`` plug-in of these residuals: rule (d), the count of
        cells with correlated residuals (see the module's constants).
    row_gain : bool
        ``sigma`` is the ``"leakage"`` plug-in: rule (e), a residual proportional to
        one output row's model (a channel gain; see :data:`GAIN_ALPHA`).
    """
    f = np.asarray(freqs, dtype=float)
    w = 2.0 * np.pi * f
    dm = damping.get(model)
    mean = {k: (a.mean(axis=0) if a.ndim > 2 + (k == "L_coef") else a) for k, a in mats.items()}
    pt = mean if point is None else point
    if decay:
        z = (decay + 1j * w)[:, None, None]
        S = pt["K"][None] + z**2 * pt["M"][None] + z * pt["C"][None]
    else:
        L = dm.L({b: pt[b][None] for b in dm.names}, w)[0]
        S = pt["K"][None] - w[:, None, None] ** 2 * pt["M"][None] + 1j * L
    Hh = np.linalg.inv(S)
    e = (H - Hh) / (sigma * (noise_level or 1.0))
    e2 = np.abs(e) ** 2

    n_b = int(min(N_BANDS, max(1, f.size // _MIN_LINES)))
    starts = np.array([ix[0] for ix in np.array_split(np.arange(f.size), n_b)])
    counts = np.diff(np.append(starts, f.size))
    misfit = np.add.reduceat(e2, starts, axis=0) / counts[:, None, None]
    lag = np.zeros(e2.shape)
    lag[:-1] = np.real(e[1:] * np.conj(e[:-1]))
    rho = np.add.reduceat(lag, starts, axis=0) / np.maximum(misfit * counts[:, None, None], 1e-300)
    bands = np.stack([f[starts], f[starts + counts - 1]], axis=1)
    ref = 1.0 if noise_level is None else float(e2.mean())
    threshold = max(_chi2_ratio(ALPHA / misfit.size, int(counts.min())), MISFIT_FLOOR)

    reasons = []
    judged = noise_level if relative_level is None else relative_level
    if judged is not None and judged > NOISE_MAX:
        reasons.append(
            f"the estimated noise level is {judged:.3g} (above {NOISE_MAX}): the model "
            f"misses {100 * min(judged, 1.0):.0f} % of |H| on {f[0]:.4g}-{f[-1]:.4g} Hz, so no "
            f"damping estimate from it is credible; fit a narrower band, measure more dofs "
            f"or model the missing effect"
        )
    bad = (misfit / ref > threshold) & (rho > RHO_MIN) & judge_misfit
    soft = (misfit / ref > FITTED_MISFIT) & (rho > RHO_MIN) & judge_misfit & fitted_sigma
    soft_used = int(soft.sum()) >= FITTED_CELLS and not bad.any()
    if soft_used:
        bad = soft
    if bad.any():
        b, i, j = np.nonzero(bad)
        cells = sorted(set(zip(b.tolist(), zip(i.tolist(), j.tolist(), strict=True), strict=True)))
        worst = tuple(int(x) for x in np.unravel_index(np.argmax(misfit), misfit.shape))
        lo, hi = bands[b.min(), 0], bands[b.max(), 1]
        els = sorted({el for _, el in cells})
        rule = (
            f"threshold {FITTED_MISFIT:g} with correlated residuals in {FITTED_CELLS} or more "
            "cells, for an error model fitted to these residuals"
            if soft_used
            else f"threshold {threshold:.3g}"
        )
        reasons.append(
            f"the misfit is {misfit[worst] / ref:.3g} times the noise in band "
            f"{bands[worst[0], 0]:.4g}-{bands[worst[0], 1]:.4g} Hz, element {worst[1:]} "
            f"({rule}; {len(cells)} band-element cells fail, in "
            f"{lo:.4g}-{hi:.4g} Hz, elements {els[:6]}{' ...' if len(els) > 6 else ''}): "
            f"an unmodelled mode or effect there; exclude that band, measure more dofs, or "
            f"model the effect (a frequency-dependent damping: model='poly')"
        )
    if local_sigma and judge_misfit:
        reasons += _correlated(rho, bands, int(counts.min()))
    if row_gain and judge_misfit:
        reasons += _row_gain(e, Hh / (sigma * (noise_level or 1.0)))
    reasons += _passivity(mats, mean, dm, w)
    level = 1.0 if noise_given else min(noise_level or 0.0, NOISE_MAX)
    floor = noise_floor(level * sigma) if (noise_given or noise_level is not None) else None
    f_lim = limiting_frequency(np.linalg.svd(H, compute_uv=False)[:, -1], f, floor)
    if f_lim is not None and f_lim < f[-1]:
        reasons.append(
            f"the band {f[0]:.4g}-{f[-1]:.4g} Hz contains the limiting frequency "
            f"{f_lim:.4g} Hz of {_these(H.shape[-1])} (a pole of the reduced dynamic "
            f"stiffness, which constant K and M cannot represent): fit below about "
            f"{f_lim / 3:.4g} Hz or measure more dofs"
        )
    return Adequacy(
        adequate=not reasons,
        reasons=tuple(reasons),
        bands=bands,
        misfit=misfit,
        rho=rho,
        reference=ref,
        threshold=float(threshold),
        noise_level=None if judged is None else float(judged),
        limiting_frequency=f_lim,
    )


def _these(n: int) -> str:
    return "this dof" if n == 1 else f"these {n} dofs"


def _correlated(rho: np.ndarray, bands: np.ndarray, n_lines: int) -> list[str]:
    """Rule (d): more cells with correlated residuals than independent ones give."""
    from scipy.stats import binom, norm

    p0 = float(norm.sf(RHO_MIN * np.sqrt(n_lines)))
    limit = int(binom.isf(ALPHA, rho.size, p0)) + 1
    hit = rho > RHO_MIN
    if hit.sum() < limit:
        return []
    b = np.nonzero(hit)[0]
    return [
        f"the residuals are correlated along frequency (lag-1 ρ > {RHO_MIN}) in "
        f"{int(hit.sum())} of {rho.size} band-element cells, in {bands[b.min(), 0]:.4g}-"
        f"{bands[b.max(), 1]:.4g} Hz (independent errors give at most {limit - 1} at "
        f"{ALPHA:g}): a systematic misfit, which the 'local' error model absorbs into its "
        f"σ (a channel gain or polarity, an unmodelled mode or effect); check the channels "
        f"(bayesdsm.diagnose), fit a narrower band or model the effect"
    ]


def _row_gain_statistic(e: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rule (e)'s regression of each output row's residual on the row's model.

    Parameters
    ----------
    e, h : ndarray, shape (n_freq, n, n), complex
        Standardised residuals ``(H − Ĥ)/σ`` and model ``Ĥ/σ``.

    Returns
    -------
    g : ndarray, shape (n,)
        Least-squares relative gain of each row's residual, ``Re Σ conj(h) e / Σ |h|²``
        (sums over lines and inputs), dimensionless.
    t : ndarray, shape (n,)
        ``g √(2 Σ |h|²)``: ``N(0, 1)`` when ``e`` is ``CN(0, 1)`` independent.
    """
    den = np.sum(np.abs(h) ** 2, axis=(0, 2))
    g = np.real(np.sum(np.conj(h) * e, axis=(0, 2))) / den
    return g, g * np.sqrt(2.0 * den)


def _row_gain(e: np.ndarray, h: np.ndarray) -> list[str]:
    """Rule (e): a residual proportional to one row's model (see :data:`GAIN_ALPHA`)."""
    from scipy.stats import norm

    g, t = _row_gain_statistic(e, h)
    z = float(norm.isf(GAIN_ALPHA / (2 * t.size)))
    bad = np.flatnonzero((np.abs(t) > z) & (np.abs(g) > GAIN_MIN))
    if not bad.size:
        return []
    i = int(bad[np.argmax(np.abs(t[bad]))])
    return [
        f"the residual of response row {i} is {100 * g[i]:+.2g} % of the model's row "
        f"(t = {t[i]:.3g} against {z:.3g}; rows {bad.tolist()} fail), coherent over every "
        f"line and input: a response channel's calibration or sensitivity is off, which "
        f"the 'leakage' error model absorbs into its σ; check the channels "
        f"(bayesdsm.diagnose) and their calibration"
    ]


def _chi2_ratio(alpha: float, n: int) -> float:
    """Upper ``alpha`` quantile of ``χ²₂ₙ/(2n)``: of a mean of ``n`` values ``|e|²``."""
    from scipy.stats import chi2

    return float(chi2.isf(alpha, 2 * n) / (2 * n))


def _passivity(mats: dict, mean: dict, dm: damping.DampingModel, w: np.ndarray) -> list[str]:
    """Rule (c): the reasons a damping is not passive (net negative, or non-PSD)."""
    out = []
    net = dm.net({b: mean[b] for b in dm.names}, w)
    if net <= 0:
        out.append(
            f"the posterior mean damping is net negative (mean trace of L(w) {net:.3g} N/m): "
            f"is H conjugated or a channel reversed? See bayesdsm.diagnose"
        )
    draws = {b: (mats[b] if mats[b].ndim > 2 + (b == "L_coef") else mats[b][None]) for b in dm.names}
    lam = np.linalg.eigvalsh(dm.L(draws, dm.psd_lines(w))).min(axis=(-2, -1))  # (n_draw,)
    p = float(np.mean(lam < 0))
    if not out and p > NONPSD_PROB:
        out.append(
            f"L(w) has a negative eigenvalue in {100 * p:.0f} % of the posterior draws (not "
            f"passive): the data exclude a PSD {dm.name} damping on this band; use the 'frf' "
            f"likelihood (PSD prior), a narrower band, or other dofs"
        )
    return out
