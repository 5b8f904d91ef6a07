"""Singular-value diagnostics of a measured FRF matrix before DSM identification.

The seed (Ozgen & Kim) shows that the inversion ``S = H⁻¹`` is dominated by the weakest
singular values of ``H``; where they sink into the noise, ``L(ω) = Imag S`` is noise.
:func:`diagnose` reports the singular values of ``H`` and of ``S``, a noise floor, and
flags what a test engineer should look at before identifying damping.

Noise model (contract convention): ``noise`` is ``None`` (estimate), a float ``r``
(complex standard deviation ``r·|H|`` per element and line) or an array of absolute
standard deviations broadcastable to ``H`` in the units of ``kind``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks, peak_widths

from . import _validate as v

__all__ = [
    "Diagnosis",
    "Flag",
    "FLAG_KINDS",
    "NoiseEstimate",
    "diagnose",
    "estimate_noise",
    "plot_diagnosis",
]

#: Every flag kind :func:`diagnose` can raise.
FLAG_KINDS = (
    "below_noise_floor",
    "negative_damping",
    "non_reciprocal",
    "incompleteness",
    "weak_mode",
    "conjugated",
)

#: Smallest log-prominence (natural log) of a dip of the smallest singular value that
#: counts as an anti-resonance of a reduced model: a factor 2 below its surroundings.
#: A complete lumped model has none (``‖K − ω²M‖`` is convex in ω², so ``σ_min(H)``
#: has no interior minimum when damping is light).
DIP_PROMINENCE = np.log(2.0)
#: A dip must survive the worst noise: ``(σ_ref − c·floor) / (σ_bottom + c·floor)`` at
#: least the factor above, with ``c`` below (floor = expected noise norm; Weyl).
DIP_NOISE = 2.0
#: Weak modes: peaks of a lower singular value between 3 % and a factor 2 in height ...
WEAK_PROMINENCE = (np.log(1.03), np.log(2.0))
#: ... well separated from the singular value above it: sorted singular values that
#: (nearly) cross make peaks that are not modes; their ratio at the peak was > 0.9 for
#: proportional and 0.7-0.8 for non-proportional damping on random chains, against
#: 0.19-0.64 for the weak modes of unmeasured absorbers.
WEAK_GAP = 0.5
#: A diagonal of L counts as negative where it is below −2 first-order standard
#: deviations on at least 5 consecutive lines (by chance: 0.023⁵ ≈ 6e-9 per start), on
#: lines whose smallest singular value is at least ``RELIABLE`` noise floors.
NEG_SIGMAS = 2.0
MIN_RUN = 5
RELIABLE = 3.0
#: Non-reciprocity: the mean of |H_ij − H_ji|² / var exceeds this (1 for noise only) and
#: its z-score exceeds ``RECIP_Z``.
RECIP_RATIO = 2.0
RECIP_Z = 5.0
#: Orders of the finite differences used to estimate the noise (the smallest estimate
#: wins: a higher order removes more of the smooth FRF, a lower one is less local).
DIFF_ORDERS = (2, 3, 4, 5, 6, 7, 8)
#: Quantile of ``|z|²`` used by the noise estimate (lines near resonances and element
#: anti-resonances, where the grid does not resolve H, sit in the upper tail).
NOISE_QUANTILE = 0.25
#: Fewer lines than this: the noise is not estimated (``noise_floor`` is ``None``).
MIN_LINES_FOR_NOISE = 16


@dataclass(frozen=True)
class Flag:
    """One finding of :func:`diagnose`.

    Attributes
    ----------
    kind : str
        One of :data:`FLAG_KINDS`.
    message : str
        What it means, in one sentence, and what to do.
    band : tuple of float or None
        ``(f_lo, f_hi)`` in Hz where it applies, or ``None`` for the whole record.
    dofs : tuple of int
        Measured dofs (0-based indices of ``H``'s rows/columns) that carry it.
    """

    kind: str
    message: str
    band: tuple[float, float] | None
    dofs: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class Diagnosis:
    """Singular-value diagnostics of an FRF matrix (see :func:`diagnose`).

    Attributes
    ----------
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.
    singular_values : ndarray, shape (n_freq, n)
        Singular values of the receptance ``H`` (m/N), descending on every line.
    dsm_singular_values : ndarray, shape (n_freq, n)
        Singular values of the dynamic stiffness ``S = H⁻¹`` (N/m), descending
        (``1/σ`` of ``H`` in reverse order; ``inf`` on singular lines).
    condition : ndarray, shape (n_freq,)
        ``σ_max / σ_min`` of ``H`` (``inf`` on singular lines).
    noise_floor : ndarray, shape (n_freq,), or None
        Expected spectral norm of the noise matrix on each line (m/N): a singular value
        below it is noise. ``None`` when the noise could not be estimated.
    noise_std : ndarray, shape (n_freq, n, n), or None
        Absolute complex standard deviation of each element of the receptance used.
    noise_level : float or None
        Relative noise level ``r`` (given or estimated) when the relative model was used.
    noise_model : str
        ``"given"``, or the model estimated from the data: ``"relative"`` or
        ``"absolute"`` (see :func:`estimate_noise`).
    limiting_frequency : float or None
        Lowest anti-resonance of the smallest singular value (Hz): above it the measured
        dofs cannot represent the structure with constant M and K. ``None`` if none.
    ill_conditioned : bool
        The smallest singular value is below the noise floor somewhere.
    flags : list of Flag
        Findings, in the order of :data:`FLAG_KINDS`.
    """

    freqs: np.ndarray
    singular_values: np.ndarray
    dsm_singular_values: np.ndarray
    condition: np.ndarray
    noise_floor: np.ndarray | None
    noise_std: np.ndarray | None
    noise_level: float | None
    noise_model: str
    limiting_frequency: float | None
    ill_conditioned: bool
    flags: list[Flag]

    def kinds(self) -> tuple[str, ...]:
        """The distinct flag kinds raised, in the order of :data:`FLAG_KINDS`."""
        raised = {fl.kind for fl in self.flags}
        return tuple(k for k in FLAG_KINDS if k in raised)

    def report(self) -> str:
        """A short plain-text report for a test engineer."""
        n = self.singular_values.shape[1]
        lines = [
            f"{n} dofs, {self.freqs.size} lines, {self.freqs[0]:g}-{self.freqs[-1]:g} Hz",
            f"condition number: median {np.median(self.condition):.3g}, "
            f"max {np.max(self.condition):.3g}",
        ]
        lines.append(_noise_line(self.noise_model, self.noise_level, self.noise_std))
        if self.limiting_frequency is not None:
            lines.append(f"limiting frequency (incomplete model): {self.limiting_frequency:.4g} Hz")
        lines.append(f"ill-conditioned: {'yes' if self.ill_conditioned else 'no'}")
        if not self.flags:
            lines.append("no flags")
        for fl in self.flags:
            band = "" if fl.band is None else f" [{fl.band[0]:.4g}-{fl.band[1]:.4g} Hz]"
            dofs = f" dofs {list(fl.dofs)}" if fl.dofs else ""
            lines.append(f"- {fl.kind}{band}{dofs}: {fl.message}")
        return "\n".join(lines)


def _noise_line(model: str, level: float | None, std: np.ndarray | None) -> str:
    """One report line describing the noise used."""
    how = "given" if model == "given" else f"estimated from the data, {model} model"
    if level is not None:
        return f"noise ({how}): {100 * level:.3g} % of |H|"
    if std is None:
        return "noise: too few lines to estimate it"
    return f"noise ({how}): absolute, median sd {np.median(std):.3g} (receptance units)"


def diagnose(
    H: np.ndarray,
    freqs: np.ndarray,
    *,
    kind: str = "receptance",
    noise: float | np.ndarray | None = None,
) -> Diagnosis:
    """Diagnose a square FRF matrix for DSM damping identification.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Measured FRF matrix, convention ``exp(+jωt)``; frequency first.
    freqs : ndarray, shape (n_freq,)
        Lines in Hz, strictly increasing, > 0.
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``; everything is evaluated on the receptance ``H / (jω)^p``.
    noise : None, float or ndarray
        ``None``: estimated by :func:`estimate_noise`. A float ``r``:
        complex standard deviation ``r·|H|``. An array broadcastable to ``H``: absolute
        complex standard deviations in the units of ``kind``.

    Returns
    -------
    Diagnosis

    Notes
    -----
    *Noise.* With ``noise=None`` the noise is estimated from the line-to-line roughness
    of H (:func:`estimate_noise`), choosing between a relative (``r·|H|``) and an
    absolute (constant per element) model.

    *Noise floor.* For a noise matrix ``E`` with independent complex entries of standard
    deviations ``σ_ij``, ``E‖E‖₂ ≲ max_i ‖σ_i·‖ + max_j ‖σ_·j‖`` (the leading term of the
    Bandeira–van Handel bound; for i.i.d. entries ``2σ√n``, the Bai–Yin limit, and an
    upper bound on the mean for Gaussian entries by Gordon's inequality). By Weyl's
    inequality every singular value moves by at most ``‖E‖₂``, so a singular value
    below this floor carries no information.

    *Negative damping.* ``L = Imag H⁻¹`` with first-order standard deviation
    ``sd(L_ij)² = ½ (|S|∘² σ∘² |S|∘²)_ij`` (``δS = −S δH S``; circular noise); a diagonal
    element below ``−2 sd`` on 5 or more consecutive lines is flagged (leakage bias),
    on lines where the smallest singular value is at least 3 noise floors (elsewhere
    first order fails and ``below_noise_floor`` says so).

    *Non-reciprocity.* For each pair ``i < j``, ``T = mean_k |H_ij − H_ji|² /
    (σ_ij² + σ_ji²)`` is 1 ± 1/√n_freq for noise alone; it is flagged when > 2 with a
    z-score > 5. A dof carrying more than half of its pairs is named (a channel gain
    error makes its whole row non-reciprocal).

    *Incompleteness.* The limiting frequency is the lowest dip of ``σ_min(H)`` at least a
    factor 2 deep that noise cannot make (:func:`limiting_frequency`): there the reduced
    DSM has a pole (a resonance of the unmeasured dofs with the measured ones held), as
    in the seed's Sec. 2.2.3. Flag band: from it to the last line.

    *Weak modes* (the seed's Fig. 23): peaks of a lower singular value ``σ_i`` (i ≥ 2),
    3 % to a factor 2 high, where ``σ_i / σ_{i−1} < 0.5`` (sorted singular values that
    cross make peaks with ratios near 1) and ``σ_i`` is above 3 noise floors. The dofs
    named are those of the largest singular vector of the mode's local bump in H.

    *Conjugation.* A passive receptance has ``−Imag H = H L Hᴴ`` PSD, so its driving-point
    imaginary parts are negative. The sign ``Σ Imag H_ii / Σ |Imag H_ii|`` is ≈ −1 for
    good data and ≈ +1 for a conjugated receptance or accelerance (or accelerance
    labelled as receptance). A conjugated mobility becomes ``−conj H`` as receptance:
    ``Imag`` keeps its sign but the mass of ``Real H⁻¹ ≈ K − ω²M`` turns negative,
    which is checked too (trace of the M fitted below half the limiting frequency).
    """
    Hm = v.frf(H)
    f = v.freqs(freqs, Hm.shape[0])
    v.choice("kind", kind, v.KINDS)
    if not np.any(Hm):
        raise ValueError(f"H is identically zero (shape {Hm.shape}): nothing to diagnose")
    sigma, level, model = _noise_receptance(noise, Hm, f, kind)
    Hr = v.to_receptance(Hm, f, kind)

    _, sv, Vh = np.linalg.svd(Hr)
    ok = sv[:, -1] > v.SINGULAR_RCOND * sv[:, 0]
    with np.errstate(divide="ignore"):
        dsm_sv = np.where(ok[:, None], 1.0 / sv[:, ::-1], np.inf)
        cond = np.where(ok, sv[:, 0] / np.where(ok, sv[:, -1], 1.0), np.inf)
    floor = None if sigma is None else noise_floor(sigma)
    flags: list[Flag] = []
    if floor is not None:
        flags += _below_floor(sv, Vh, floor, f)
    S = np.full_like(Hr, np.nan)
    S[ok] = np.linalg.inv(Hr[ok])
    if sigma is not None:
        # first-order statistics only hold where the inversion is not noise-dominated
        flags += _negative_damping(S, sigma, ok, sv[:, -1] >= RELIABLE * floor, f)
        flags += _non_reciprocal(Hr, sigma, f)
    f_lim = limiting_frequency(sv[:, -1], f, floor)
    if f_lim is not None:
        flags.append(_incompleteness_flag(f_lim, f, Vh))
    flags += _weak_modes(Hr, sv, f, floor)
    reliable = np.ones(f.size, dtype=bool) if floor is None else sv[:, -1] >= RELIABLE * floor
    flags += _conjugated(Hr, S, ok, reliable, f, kind, f_lim)
    flags.sort(key=lambda fl: FLAG_KINDS.index(fl.kind))
    ill = bool(floor is not None and np.any(sv[:, -1] < floor))
    return Diagnosis(
        freqs=f,
        singular_values=sv,
        dsm_singular_values=dsm_sv,
        condition=cond,
        noise_floor=floor,
        noise_std=sigma,
        noise_level=level,
        noise_model=model,
        limiting_frequency=f_lim,
        ill_conditioned=ill,
        flags=flags,
    )


# ----------------------------------------------------------------------------- noise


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
    Hm = v.frf(H, square=False)
    v.freqs(freqs, Hm.shape[0])
    v.choice("kind", kind, v.KINDS)
    if Hm.shape[0] < MIN_LINES_FOR_NOISE:
        raise ValueError(
            f"H has {Hm.shape[0]} lines; estimating the noise needs at least "
            f"{MIN_LINES_FOR_NOISE} (pass noise= instead)"
        )
    return _estimate(Hm)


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


def _noise_receptance(
    noise: object, Hm: np.ndarray, f: np.ndarray, kind: str
) -> tuple[np.ndarray | None, float | None, str]:
    """Absolute sd of the receptance's elements, the relative level, and the noise model.

    The model is ``"given"``, or the estimated ``"relative"`` / ``"absolute"`` (``None``
    sd when there are too few lines to estimate it).
    """
    if noise is None:
        if Hm.shape[0] < MIN_LINES_FOR_NOISE:
            return None, None, "relative"
        est = _estimate(Hm)
        sd, level, model = est.std, est.level, est.model
    else:
        sd = v.noise_std(noise, Hm)
        level = float(noise) if np.isscalar(noise) else None
        model = "given"
    p = v.KIND_POWER[kind]
    return sd / (v.omega(f) ** p)[:, None, None], level, model


def noise_floor(sigma: np.ndarray) -> np.ndarray:
    """Expected spectral norm of a noise matrix per line, shape (n_freq,).

    ``max_i ‖σ_i·‖₂ + max_j ‖σ_·j‖₂`` for complex standard deviations ``σ`` of shape
    (n_freq, n, n); ``2σ√n`` for i.i.d. entries.
    """
    return floor_from_var(sigma**2)


def floor_from_var(var: np.ndarray) -> np.ndarray:
    """:func:`noise_floor` from the variances ``σ²``, shape (..., n, n) → (...)."""
    return np.sqrt(var.sum(axis=-1).max(axis=-1)) + np.sqrt(var.sum(axis=-2).max(axis=-1))


def dsm_var(S: np.ndarray, var: np.ndarray) -> np.ndarray:
    """First-order variance of ``L = Imag H⁻¹`` (same shape as ``S``, (..., n, n)).

    ``δS = −S δH S``; for circular complex noise with independent elements of variance
    ``var_ab = σ_ab²``, ``var δL_ij = ½ Σ_ab |S_ia|² σ_ab² |S_bj|²``.
    """
    A = S.real**2 + S.imag**2
    return 0.5 * (A @ var @ A)


def dsm_var_total(S: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``Σ_ij`` of :func:`dsm_var` without forming it, shape (...).

    ``Σ_ij (A σ² A)_ij = Σ_ab (Σ_i A_ia) σ_ab² (Σ_j A_bj)`` with ``A = |S|∘²``: O(n²)
    per matrix instead of two matrix products.
    """
    A = S.real**2 + S.imag**2
    return 0.5 * np.einsum("...a,...ab,...b->...", A.sum(axis=-2), var, A.sum(axis=-1))


def dsm_std(S: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """First-order standard deviation of ``L = Imag H⁻¹`` (same shape as ``S``).

    The square root of :func:`dsm_var` for complex standard deviations ``σ``.
    """
    return np.sqrt(dsm_var(S, sigma**2))


# ----------------------------------------------------------------------------- flags


def _runs(mask: np.ndarray, min_len: int = 1, max_gap: int = 2) -> list[tuple[int, int]]:
    """Runs of True as (start, stop) inclusive, merging runs separated by <= max_gap."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > max_gap + 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    stops = np.concatenate([idx[breaks], [idx[-1]]])
    return [
        (int(a), int(b))
        for a, b in zip(starts, stops, strict=True)
        if int(mask[a : b + 1].sum()) >= min_len
    ]


def _major(weights: np.ndarray) -> tuple[int, ...]:
    """Indices whose weight is at least half the largest."""
    w = np.asarray(weights, dtype=float)
    if w.size == 0 or not np.any(w > 0):
        return ()
    return tuple(int(i) for i in np.flatnonzero(w >= 0.5 * w.max()))


def _below_floor(sv: np.ndarray, Vh: np.ndarray, floor: np.ndarray, f: np.ndarray) -> list[Flag]:
    below = sv < floor[:, None]
    out = []
    # one flag per band: runs closer than 1 % of the record (at least 2 lines) are merged
    for a, b in _runs(below[:, -1], max_gap=max(2, f.size // 100)):
        m = int(below[a : b + 1].sum(axis=1).max())
        # dofs that make up the right singular vectors lost in the noise
        w = np.sum(np.abs(Vh[a : b + 1, -m:, :]) ** 2, axis=(0, 1))
        out.append(
            Flag(
                "below_noise_floor",
                f"From {f[a]:.4g} to {f[b]:.4g} Hz the {m} weakest singular value(s) of H are below "
                f"the noise floor, so H⁻¹ and the damping there are dominated by noise: measure "
                f"fewer dofs (see advise_dofs), average more, or leave these lines out of the fit.",
                (float(f[a]), float(f[b])),
                _major(w),
            )
        )
    return out


def _negative_damping(
    S: np.ndarray, sigma: np.ndarray, ok: np.ndarray, reliable: np.ndarray, f: np.ndarray
) -> list[Flag]:
    """Runs of significantly negative diagonal L on lines where first order holds."""
    n = S.shape[1]
    Ld = np.full((f.size, n), np.nan)
    sd = np.full((f.size, n), np.nan)
    Ld[ok] = np.diagonal(S[ok].imag, axis1=1, axis2=2)
    sd[ok] = np.diagonal(dsm_std(S[ok], sigma[ok]), axis1=1, axis2=2)
    neg = np.zeros((f.size, n), dtype=bool)
    neg[ok] = Ld[ok] < -NEG_SIGMAS * sd[ok]
    neg &= reliable[:, None]
    runs = np.zeros_like(neg)
    for i in range(n):
        for a, b in _runs(neg[:, i], min_len=MIN_RUN, max_gap=0):
            runs[a : b + 1, i] = True
    out = []
    for a, b in _runs(np.any(runs, axis=1), max_gap=0):
        dofs = tuple(int(i) for i in np.flatnonzero(np.any(runs[a : b + 1], axis=0)))
        out.append(
            Flag(
                "negative_damping",
                f"From {f[a]:.4g} to {f[b]:.4g} Hz the driving-point damping L_ii = Imag(H⁻¹)_ii of "
                f"dof(s) {list(dofs)} is significantly negative, which a passive structure cannot "
                f"do: this is the bias signature of leakage (or of a wrong sign/unit convention); "
                f"use a longer record, a window or periodic excitation, and re-measure.",
                (float(f[a]), float(f[b])),
                dofs,
            )
        )
    return out


def _non_reciprocal(Hr: np.ndarray, sigma: np.ndarray, f: np.ndarray) -> list[Flag]:
    n = Hr.shape[1]
    if n < 2:
        return []
    iu, ju = np.triu_indices(n, 1)
    D = Hr[:, iu, ju] - Hr[:, ju, iu]
    var = sigma[:, iu, ju] ** 2 + sigma[:, ju, iu] ** 2
    var = np.maximum(var, np.finfo(float).tiny)
    T = np.mean(np.abs(D) ** 2 / var, axis=0)  # 1 for noise only; sd 1/sqrt(n_freq)
    z = (T - 1.0) * np.sqrt(f.size)
    bad = (T > RECIP_RATIO) & (z > RECIP_Z)
    if not np.any(bad):
        return []
    count = np.zeros(n)
    for i, j in zip(iu[bad], ju[bad], strict=True):
        count[i] += 1
        count[j] += 1
    carriers = tuple(int(i) for i in np.flatnonzero(count > (n - 1) / 2)) if n > 2 else (0, 1)
    if not carriers:
        carriers = tuple(sorted({int(i) for i in np.concatenate([iu[bad], ju[bad]])}))
    detail = ""
    if len(carriers) == 1 and n > 2:
        detail = _row_ratio(Hr, carriers[0], f)
    pairs = int(bad.sum())
    return [
        Flag(
            "non_reciprocal",
            f"H is not symmetric beyond the noise on {pairs} of {iu.size} dof pairs, carried by "
            f"dof(s) {list(carriers)}{detail}: check the calibration, polarity and timing of "
            f"those channels and any exciter attachment before identifying damping.",
            None,
            carriers,
        )
    ]


def _row_ratio(Hr: np.ndarray, c: int, f: np.ndarray) -> str:
    """Describe row ``c`` against column ``c`` as a gain (and a delay where there is one).

    ``ρ(f) = median_j H_cj / H_jc``; gain ``g = ±median |ρ|`` (sign of the median real
    part: −1 is a reversed polarity); delay ``τ`` from the least-squares slope of the
    phase of ``±ρ``, ``arg = −2πfτ``, reported when it reaches 0.05 rad in the band.
    """
    others = [j for j in range(Hr.shape[1]) if j != c]
    den = Hr[:, others, c]
    den = np.where(den == 0, np.finfo(float).tiny, den)
    q = Hr[:, c, others] / den
    rho = np.median(q.real, axis=1) + 1j * np.median(q.imag, axis=1)
    sign = 1.0 if np.median(rho.real) >= 0 else -1.0
    g = sign * float(np.median(np.abs(rho)))
    tau = -float(np.sum(f * np.angle(sign * rho)) / (2 * np.pi * np.sum(f**2)))
    out = f" (row {c} is {g:.3g} times column {c}"
    if abs(2 * np.pi * f[-1] * tau) >= 0.05:
        out += f" and delayed by {tau * 1e3:.3g} ms"
    return out + ": a gain, polarity or timing error of that channel, or an exciter loading that dof?)"


def limiting_frequency(
    sv_min: np.ndarray, f: np.ndarray, floor: np.ndarray | None = None
) -> float | None:
    """Lowest anti-resonance (deep local minimum) of the smallest singular value, in Hz.

    A dip at least a factor 2 (``DIP_PROMINENCE``) below the lower of its two shoulders
    counts. With a noise floor, the dip must stay that deep after moving the shoulder
    down and the bottom up by ``DIP_NOISE`` floors, so that noise makes no dips. ``None``
    when there is none (as for a complete model).
    """
    if sv_min.size < 3:
        return None
    y = -np.log(np.maximum(sv_min, np.finfo(float).tiny))
    pk, props = find_peaks(y, prominence=DIP_PROMINENCE)
    if floor is not None and pk.size:
        ref = sv_min[pk] * np.exp(props["prominences"])
        # the shoulder setting the prominence is the lower (in σ) of the two bases
        base = np.where(
            sv_min[props["left_bases"]] < sv_min[props["right_bases"]],
            props["left_bases"],
            props["right_bases"],
        )
        depth = (ref - DIP_NOISE * floor[base]) / (sv_min[pk] + DIP_NOISE * floor[pk])
        pk = pk[depth >= np.exp(DIP_PROMINENCE)]
    return float(f[pk[0]]) if pk.size else None


def _incompleteness_flag(f_lim: float, f: np.ndarray, Vh: np.ndarray) -> Flag:
    k = int(np.searchsorted(f, f_lim))
    k = min(k, f.size - 1)
    w = np.abs(Vh[k, -1, :]) ** 2
    return Flag(
        "incompleteness",
        f"The smallest singular value has an anti-resonance at {f_lim:.4g} Hz: near and above "
        f"it these dofs cannot represent the structure with constant mass and stiffness "
        f"(incomplete model), so fit damping well below it (the seed used about a third) "
        f"or measure more dofs.",
        (float(f_lim), float(f[-1])),
        _major(w),
    )


def _weak_modes(H: np.ndarray, sv: np.ndarray, f: np.ndarray, floor: np.ndarray | None) -> list[Flag]:
    out = []
    n = sv.shape[1]
    lo, hi = WEAK_PROMINENCE
    for i in range(1, n):
        y = np.log(np.maximum(sv[:, i], np.finfo(float).tiny))
        pk, props = find_peaks(y, prominence=lo)
        widths = peak_widths(y, pk, rel_height=0.5)[0] if pk.size else np.zeros(0)
        for p, prom in zip(pk, props["prominences"], strict=True):
            if prom > hi or sv[p, i] / sv[p, i - 1] > WEAK_GAP:
                continue
            if floor is not None:
                # above the noise, and a peak much larger than the noise's jitter
                if sv[p, i] < 3 * floor[p] or prom < 3 * floor[p] / sv[p, i]:
                    continue
            # the mode's own shape: the local bump of H over its background, rank-1 part
            k = max(2, int(np.ceil(widths[pk == p][0])))
            a, b = max(p - k, 0), min(p + k, f.size - 1)
            bump = H[p] - 0.5 * (H[a] + H[b])
            u = np.linalg.svd(bump)[0][:, 0]
            dofs = _major(np.abs(u) ** 2)
            out.append(
                Flag(
                    "weak_mode",
                    f"Singular value {i + 1} has a small peak at {f[p]:.4g} Hz: a mode the measured "
                    f"dofs barely see (e.g. torsion, or a mode of unmeasured parts) that will spike "
                    f"the damping there; leave the lines around it out of the fit, or add dofs "
                    f"that move in that mode.",
                    (float(f[max(p - 1, 0)]), float(f[min(p + 1, f.size - 1)])),
                    dofs,
                )
            )
    return out


def _conjugated(
    Hr: np.ndarray,
    S: np.ndarray,
    ok: np.ndarray,
    reliable: np.ndarray,
    f: np.ndarray,
    kind: str,
    f_lim: float | None,
) -> list[Flag]:
    """Sign checks of the receptance: Imag H_ii < 0 (damping) and a positive mass.

    Conjugating a receptance or accelerance flips ``Imag H_r``; conjugating a mobility
    gives ``H_r → −conj H_r``, which keeps ``Imag H_r`` but flips ``Real S``: a negative
    mass in ``Real S ≈ K − ω²M``.
    """
    d = np.diagonal(Hr, axis1=1, axis2=2).imag
    total = np.sum(np.abs(d))
    sign = float(np.sum(d) / total) if total > 0 else -1.0
    mass = 1.0
    # constant M and K only describe the lines well below an incompleteness limit, and
    # only lines that are not noise-dominated say anything about the sign
    use = ok & reliable if f_lim is None else ok & reliable & (f < 0.5 * f_lim)
    if np.count_nonzero(use) >= 3:
        w2 = v.omega(f[use]) ** 2
        X = np.stack([np.ones_like(w2), -w2], axis=1)
        rs = np.diagonal(S[use].real, axis1=1, axis2=2)
        coef, *_ = np.linalg.lstsq(X / np.linalg.norm(X, axis=0), rs, rcond=None)
        mass = float(np.sum(coef[1]))
    if sign > 0:
        dofs = tuple(int(i) for i in np.flatnonzero(np.sum(d, axis=0) > 0))
        what = (
            f"the driving-point FRFs have mostly positive imaginary parts (sign index "
            f"{sign:+.2f}, −1 expected for a passive structure in exp(+jωt))"
        )
    elif mass < 0:
        dofs = tuple(range(Hr.shape[1]))
        what = (
            "Real H⁻¹ rises with ω² (negative mass), as a conjugated mobility gives once "
            "converted to receptance"
        )
    else:
        return []
    return [
        Flag(
            "conjugated",
            f"As {kind}, {what}: the data look conjugated (exp(−jωt) convention or a conjugated "
            f"cross-spectrum) or are of another kind (a rigid-body drift cut by a short record "
            f"also does this); use H.conj() or the right kind=, otherwise damping or mass come "
            f"out negative.",
            None,
            dofs,
        )
    ]


# ----------------------------------------------------------------------------- plots


def plot_diagnosis(diagnosis: Diagnosis, ax: object = None) -> object:
    """Plot the singular values of H, the noise floor and the flagged bands.

    Parameters
    ----------
    diagnosis : Diagnosis
        Result of :func:`diagnose`.
    ax : matplotlib Axes, optional
        Where to draw; a new figure is made when omitted.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4))
    f = diagnosis.freqs
    sv = diagnosis.singular_values
    for i in range(sv.shape[1]):
        ax.semilogy(f, sv[:, i], lw=1.2, label=f"σ{i + 1}")
    if diagnosis.noise_floor is not None:
        ax.semilogy(f, diagnosis.noise_floor, "k--", lw=1, label="noise floor")
    colours = {
        "below_noise_floor": "tab:red",
        "negative_damping": "tab:purple",
        "incompleteness": "tab:orange",
        "weak_mode": "tab:green",
    }
    seen = set()
    for fl in diagnosis.flags:
        if fl.band is None or fl.kind not in colours:
            continue
        label = None if fl.kind in seen else fl.kind
        seen.add(fl.kind)
        ax.axvspan(*fl.band, color=colours[fl.kind], alpha=0.15, label=label)
    if diagnosis.limiting_frequency is not None:
        ax.axvline(diagnosis.limiting_frequency, color="tab:orange", ls=":")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("singular values of H (m/N)")
    ax.legend(fontsize=7, ncol=2)
    return ax
