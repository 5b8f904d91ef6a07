"""The driver :func:`diagnose`: one SVD and one inversion, then every detector."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from .. import _validate as v
from .._linalg import ldexp
from .._prepare import prepare
from ..errors import ConventionWarning
from . import detectors as det
from .noise_estimate import noise_floor, receptance_noise
from .types import FLAG_KINDS, Diagnosis, Flag

__all__ = ["diagnose"]


def diagnose(
    H: np.ndarray,
    freqs: np.ndarray | None = None,
    *,
    kind: str = "receptance",
    noise: float | np.ndarray | None = None,
) -> Diagnosis:
    """Diagnose a square FRF matrix for DSM damping identification.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Measured FRF matrix, convention ``exp(+jωt)``; frequency first. Or an
        :class:`bayesdsm.io.FRFData` (``freqs`` and ``kind`` from it).
    freqs : ndarray, shape (n_freq,), optional
        Lines in Hz, strictly increasing, > 0 (omit with an ``FRFData``).
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``; everything is evaluated on the receptance ``H / (jω)^p``.
    noise : None, float or ndarray
        ``None``: estimated by :func:`estimate_noise`. A float ``r``:
        complex standard deviation ``r·|H|``. An array broadcastable to ``H``: absolute
        complex standard deviations in the units of ``kind``.

    Returns
    -------
    Diagnosis

    Warns
    -----
    ConventionWarning
        When the data fail the passivity or light-damping vote (``"conjugated"`` flag).

    Raises
    ------
    ValueError, TypeError
        As :func:`bayesdsm._prepare.prepare` (at least 3 lines, the viscous model's
        :func:`~bayesdsm._prepare.min_lines`; singular lines are allowed and reported
        as such), or for an identically zero ``H``.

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

    *Conjugation and kind* (:mod:`bayesdsm._convention`): on each line ``tr Imag H⁻¹``
    must be ≥ 0 (passivity) and ``‖Real H⁻¹‖ > ‖Imag H⁻¹‖`` (light damping). Each line
    votes with the sign of ``tr Imag H⁻¹``, weighted by ``min(1, |tr Imag H⁻¹| / 2 sd)``
    (first-order sd, so noisy lines weigh little): a mean below −0.25 means conjugated
    data or an even kind error (accelerance read as receptance); more than half of the
    lines damping-dominated means an odd kind error (mobility read as receptance). A
    conjugated mobility (``H⁻¹ → −conj H⁻¹``) passes both but gives a negative mass in
    ``Real H⁻¹ ≈ K − ω²M`` (fitted on reliable lines below half the limiting
    frequency), which is checked too. Any of these raises the ``"conjugated"`` flag; the
    two votes also a :class:`~bayesdsm.ConventionWarning` (the mass sign alone does not:
    a suspension resonance among the lowest lines can bend ``Real H⁻¹`` upwards too).

    *Scale.* Everything is computed on ``2^−e H`` (``2^e`` the power of two above
    ``max |H|``, an exact scaling) and scaled back: the result does not depend on the
    units of ``H``.
    """
    m0 = prepare(H, freqs, kind=kind, noise=noise, nonsingular=False)
    if not np.any(m0.H):
        raise ValueError(f"H is identically zero (shape {m0.shape}): nothing to diagnose")
    # work on 2^−e H (exact): singular values scale back exactly, ratios do not change
    e = m0.h_exp
    m = replace(
        m0,
        H=ldexp(m0.H, -e),
        receptance=ldexp(m0.receptance, -e),
        noise_std=None if m0.noise_std is None else ldexp(m0.noise_std, -e),
    )
    sigma, level, model = receptance_noise(m)
    Hr, f = m.receptance, m.freqs

    _, sv, Vh = np.linalg.svd(Hr)
    ok = sv[:, -1] > v.SINGULAR_RCOND * sv[:, 0]
    with np.errstate(divide="ignore"):
        dsm_sv = np.where(ok[:, None], 1.0 / sv[:, ::-1], np.inf)
        cond = np.where(ok, sv[:, 0] / np.where(ok, sv[:, -1], 1.0), np.inf)
    floor = None if sigma is None else noise_floor(sigma)
    flags: list[Flag] = []
    if floor is not None:
        flags += det.below_floor(sv, Vh, floor, f)
    S = np.full_like(Hr, np.nan)
    S[ok] = np.linalg.inv(Hr[ok])
    if sigma is not None:
        # first-order statistics only hold where the inversion is not noise-dominated
        flags += det.negative_damping(S, sigma, ok, sv[:, -1] >= det.RELIABLE * floor, f)
        flags += det.non_reciprocal(Hr, sigma, f)
    f_lim = det.limiting_frequency(sv[:, -1], f, floor)
    if f_lim is not None:
        flags.append(det.incompleteness(f_lim, f, Vh))
    flags += det.weak_modes(Hr, sv, f, floor)
    reliable = np.ones(f.size, dtype=bool) if floor is None else sv[:, -1] >= det.RELIABLE * floor
    conj = det.conjugated(S, sigma, ok, reliable, f, m.kind, f_lim)
    if conj and "negative mass" not in conj[0].message:
        # the votes of bayesdsm._convention; the mass sign alone is a flag, not a warning
        # (a suspension resonance in the lowest lines also bends Real H⁻¹ upwards)
        warnings.warn(conj[0].message, ConventionWarning, stacklevel=2)
    flags += conj
    flags.sort(key=lambda fl: FLAG_KINDS.index(fl.kind))
    ill = bool(floor is not None and np.any(sv[:, -1] < floor))
    return Diagnosis(
        freqs=f,
        singular_values=ldexp(sv, e),
        dsm_singular_values=ldexp(dsm_sv, -e),
        condition=cond,
        noise_floor=None if floor is None else ldexp(floor, e),
        noise_std=None if sigma is None else ldexp(sigma, e),
        noise_level=level,
        noise_model=model,
        limiting_frequency=f_lim,
        ill_conditioned=ill,
        flags=flags,
    )
