"""The driver :func:`diagnose`: one SVD and one inversion, then every detector."""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from .._prepare import prepare
from . import detectors as det
from .noise_estimate import noise_floor, receptance_noise
from .types import FLAG_KINDS, Diagnosis, Flag

__all__ = ["diagnose"]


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

    *Conjugation.* A passive receptance has ``−Imag H = H L Hᴴ`` PSD, so its driving-point
    imaginary parts are negative. The sign ``Σ Imag H_ii / Σ |Imag H_ii|`` is ≈ −1 for
    good data and ≈ +1 for a conjugated receptance or accelerance (or accelerance
    labelled as receptance). A conjugated mobility becomes ``−conj H`` as receptance:
    ``Imag`` keeps its sign but the mass of ``Real H⁻¹ ≈ K − ω²M`` turns negative,
    which is checked too (trace of the M fitted below half the limiting frequency).
    """
    m = prepare(H, freqs, kind=kind, noise=noise, nonsingular=False)
    if not np.any(m.H):
        raise ValueError(f"H is identically zero (shape {m.shape}): nothing to diagnose")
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
    flags += det.conjugated(Hr, S, ok, reliable, f, m.kind, f_lim)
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
