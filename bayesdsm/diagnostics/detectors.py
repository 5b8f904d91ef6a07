"""The six detectors of :func:`bayesdsm.diagnose`, one function per flag kind.

Each takes the arrays :func:`~bayesdsm.diagnostics.diagnose` computed once (receptance,
its SVD, the dynamic stiffness, the noise) and returns the flags it raises. The
reasoning behind each threshold is in the Notes of :func:`~bayesdsm.diagnostics.diagnose`.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import find_peaks, peak_widths

from .. import _validate as v
from .._convention import PASSIVE_VOTE, convention
from ..propagation import dsm_std
from .types import Flag

__all__ = [
    "below_floor",
    "negative_damping",
    "non_reciprocal",
    "limiting_frequency",
    "incompleteness",
    "weak_modes",
    "conjugated",
]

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


def below_floor(sv: np.ndarray, Vh: np.ndarray, floor: np.ndarray, f: np.ndarray) -> list[Flag]:
    """Bands where singular values of ``H`` are below the noise floor.

    ``sv`` (n_freq, n) and ``Vh`` (n_freq, n, n) are the SVD of the receptance,
    ``floor`` (n_freq,) the noise floor; one flag per band, naming the dofs of the lost
    right singular vectors.
    """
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


def negative_damping(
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


def non_reciprocal(Hr: np.ndarray, sigma: np.ndarray, f: np.ndarray) -> list[Flag]:
    """``H_ij − H_ji`` beyond the noise ``sigma`` (n_freq, n, n), and the dofs carrying it."""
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


def incompleteness(f_lim: float, f: np.ndarray, Vh: np.ndarray) -> Flag:
    """The flag of a limiting frequency ``f_lim`` (Hz): band ``f_lim`` to the last line."""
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


def weak_modes(H: np.ndarray, sv: np.ndarray, f: np.ndarray, floor: np.ndarray | None) -> list[Flag]:
    """Small peaks of the lower singular values ``sv[:, 1:]``: modes the dofs barely see."""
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


def conjugated(
    S: np.ndarray,
    sigma: np.ndarray | None,
    ok: np.ndarray,
    reliable: np.ndarray,
    f: np.ndarray,
    kind: str,
    f_lim: float | None,
) -> list[Flag]:
    """The sign and unit test of :mod:`bayesdsm._convention`, plus a positive mass.

    The passivity vote (``tr Imag S ≥ 0``, each line weighted by its reliability) and
    the light-damping vote (``‖Real S‖ > ‖Imag S‖`` on most lines) see conjugation of a
    receptance or accelerance and every error of the kind; a few noisy lines cannot
    outvote the band. Conjugating a mobility gives ``S → −conj S``, which keeps both but
    flips ``Real S``: a negative mass in ``Real S ≈ K − ω²M``, fitted on the reliable
    lines below half the limiting frequency. The dofs named are those whose own
    ``Imag S_ii`` votes negative (all dofs for the other failures).
    """
    vote, swapped, per_dof, problem = convention(S[ok], None if sigma is None else sigma[ok])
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
    n = S.shape[1]
    if problem is not None:
        neg = tuple(int(i) for i in np.flatnonzero(per_dof < -PASSIVE_VOTE))
        dofs = neg if vote < -PASSIVE_VOTE and neg else tuple(range(n))
        what = problem
    elif mass < 0:
        dofs = tuple(range(n))
        what = (
            "Real H⁻¹ rises with ω² (negative mass), as a conjugated mobility gives once "
            "converted to receptance: the data look conjugated"
        )
    else:
        return []
    return [
        Flag(
            "conjugated",
            f"As {kind}, {what} (a rigid-body drift cut by a short record can also do "
            f"this); use H.conj() or the right kind=, otherwise damping or mass come out "
            f"negative.",
            None,
            dofs,
        )
    ]
