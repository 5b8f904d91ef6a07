"""A modal starting point for the FRF-domain least-squares fit.

The DSM estimate (``dsm``) is the natural start of the FRF-domain fit, but where the
dof set is ill-conditioned its C, K and M carry the noise amplified by ``1/σ_min²``
(the seed paper's variance error) and synthesise an H with its poles in the wrong
place: the least-squares fit then stops in a local optimum, often outside the prior's
support. This start is built from H itself instead:

1. the ``n`` most prominent peaks of ``‖H(ω)‖_F`` give the poles ``Ω_r`` (the peak line)
   and ``σ_r`` (half the half-power bandwidth);
2. real symmetric residues ``R_r`` solve ``H(ω) ≈ Σ_r R_r / (Ω_r² − ω² + 2jσ_rω) + A + B/ω²``
   by linear least squares (``A``, ``B`` absorb the modes outside the band and are
   dropped);
3. ``φ_r φ_rᵀ`` is the rank-one part of ``R_r``, ``Φ = [φ_1 … φ_n]``, and the system
   whose modes these are is ``M = Φ⁻ᵀΦ⁻¹``, ``K = Φ⁻ᵀ diag(Ω²) Φ⁻¹``,
   ``C = Φ⁻ᵀ diag(2σ) Φ⁻¹`` (passive by construction).

Convention: ``exp(+jωt)``, receptance ``H = (K − ω²M + jL(ω))⁻¹``, ω in rad/s.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import find_peaks

__all__ = ["modal_start"]

#: Largest condition number of Φ for which the start is built.
_MAX_COND = 1e12


def modal_start(H: np.ndarray, w: np.ndarray, blocks: list[tuple[str, int]]) -> dict | None:
    """K, M and the damping blocks of the system whose modes are the peaks of ``H``.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Receptance (m/N).
    w : ndarray, shape (n_freq,)
        Circular frequencies (rad/s), increasing.
    blocks : list of (str, int)
        The damping blocks to fill (``C``; ``D``; or ``C`` and ``D``, which get half
        of the modal loss each).

    Returns
    -------
    dict or None
        ``{"K", "M", <damping blocks>}``, arrays of shape (n, n); ``None`` for the
        polynomial model (``L_coef``), where the band holds fewer than ``n`` peaks, or
        where the mode shapes are (numerically) dependent.
    """
    names = dict(blocks)
    if "L_coef" in names:
        return None  # the polynomial L(ω) starts from its DSM fit
    n = H.shape[-1]
    mag = np.sqrt(np.sum(np.abs(H) ** 2, axis=(1, 2)))
    idx, props = find_peaks(mag, prominence=0.0)
    if idx.size < n:
        return None
    idx = np.sort(idx[np.argsort(props["prominences"])[::-1][:n]])
    Om = w[idx]
    sig = np.array([_half_power(mag, w, k) for k in idx])
    D = 1.0 / (Om[None] ** 2 - w[:, None] ** 2 + 2j * sig[None] * w[:, None])  # (F, n_modes)
    basis = np.concatenate([D, np.ones((w.size, 1)), 1.0 / w[:, None] ** 2], axis=1)
    A = np.concatenate([basis.real, basis.imag])
    iu = np.triu_indices(n)
    y = H[:, iu[0], iu[1]]
    coef = np.linalg.lstsq(A, np.concatenate([y.real, y.imag]), rcond=None)[0][:n]
    Phi = np.empty((n, n))
    for r in range(n):  # a loop over the handful of modes
        R = np.zeros((n, n))
        R[iu] = coef[r]
        R = R + np.triu(R, 1).T
        lam, U = np.linalg.eigh(R)
        top = int(np.argmax(np.abs(lam)))
        Phi[:, r] = U[:, top] * np.sqrt(abs(lam[top]))
    if not np.all(np.isfinite(Phi)) or np.linalg.cond(Phi) > _MAX_COND:
        return None
    Pi = np.linalg.inv(Phi)

    def modal(d: np.ndarray) -> np.ndarray:
        out = Pi.T @ np.diag(d) @ Pi
        return 0.5 * (out + out.T)

    out = {"K": modal(Om**2), "M": modal(np.ones(n))}
    if "C" in names and "D" in names:
        out["C"], out["D"] = modal(sig), modal(sig * Om)  # half of the loss each
    elif "C" in names:
        out["C"] = modal(2 * sig)
    elif "D" in names:
        out["D"] = modal(2 * sig * Om)
    return out


def _half_power(mag: np.ndarray, w: np.ndarray, k: int) -> float:
    """Half the half-power bandwidth (rad/s) of the peak at line ``k`` of ``mag``.

    Interpolated linearly in ``mag²``; at least a quarter of the line spacing (a peak
    narrower than the lines is resolved by the least-squares fit that follows).
    """
    half = 0.5 * mag[k] ** 2
    p2 = mag**2
    below_lo = np.nonzero(p2[:k] <= half)[0]
    below_hi = k + np.nonzero(p2[k:] <= half)[0]
    w_lo = (
        w[0]
        if below_lo.size == 0
        else np.interp(half, p2[below_lo[-1] : below_lo[-1] + 2], w[below_lo[-1] : below_lo[-1] + 2])
    )
    w_hi = (
        w[-1]
        if below_hi.size == 0
        else np.interp(
            half, p2[below_hi[0] - 1 : below_hi[0] + 1][::-1], w[below_hi[0] - 1 : below_hi[0] + 1][::-1]
        )
    )
    dw = np.diff(w).min() if w.size > 1 else w[0]
    return float(max(0.5 * (w_hi - w_lo), 0.25 * dw))
