"""Posterior predictive checks of the base fit whose patterns point at causes.

Each statistic is scaled so that it is about 1 (or 0) when the base model is right:

- ``row_residual`` / ``col_residual`` ``(n,)``: mean squared standardised residual per
  response channel / per exciter. A channel effect (gain, delay) raises one row; an
  exciter effect (mass loading) spreads over the columns.
- ``reciprocity`` ``(n,)``: mean of ``|H_ij − H_ji|² / (σ²_ij + σ²_ji)`` over ``j ≠ i`` for
  each row ``i``; about 1 for a reciprocal structure. One high row points at a channel.
- ``residual_lag1``: correlation of consecutive lines' standardised residuals, about 0
  for white noise; structure over frequency (leakage, a missing mode, wrong damping law)
  makes it positive.
- ``L_terms``: the DSM fit ``L(ω) ≈ A₀ + ωA₁ + ω²A₂`` on the data, as the norms of
  ``A₀`` and ``ω̄²A₂`` relative to ``ω̄A₁`` (ω̄ the mean line): a constant part suggests
  structural damping, a quadratic part a frequency-dependent law.
- ``negative_L_diag``: fraction of lines with a negative diagonal element of
  ``L = Imag H⁻¹`` (0 for a passive structure; a conjugated FRF gives 1; a delay or
  leakage gives bands of negative values).
- ``truncation``: peak-to-median ratio of the residual's time profile
  ``|Σ_k z_k e^{jω_k t}|²`` and the time ``t`` (s) of its peak: a few for white
  residuals, large when a record was truncated at ``t`` (leakage).
- ``noise``: the relative noise level ``r`` fitted by the base model.
"""

from __future__ import annotations

import numpy as np

from .._linalg import inv
from ..dsm import fit_arrays
from ._model import Data
from .leakage import time_profile


def base_checks(data: Data, H_fit: np.ndarray, r2: float) -> dict:
    """The checks above for a base fit ``H_fit`` ``(n_freq, n, n)`` of squared level ``r2``."""
    z = (H_fit - data.H) * data.w / np.sqrt(r2)
    a2 = np.abs(z) ** 2
    n = data.n
    sig2 = r2 / data.w**2
    rec = np.abs(data.H - np.swapaxes(data.H, 1, 2)) ** 2 / (sig2 + np.swapaxes(sig2, 1, 2))
    off = ~np.eye(n, dtype=bool)
    recip = np.array([rec[:, i, off[i]].mean() for i in range(n)]) if n > 1 else np.zeros(1)
    zf = z.reshape(z.shape[0], -1)
    lag1 = float(np.real(np.sum(np.conj(zf[1:]) * zf[:-1])) / np.sum(np.abs(zf) ** 2))
    L = inv(data.H).imag
    p = fit_arrays(inv(data.H), data.omega, "poly", 2)
    wb = float(np.mean(data.omega))
    a1 = np.linalg.norm(p["coef"][1]) * wb
    neg = np.any(np.diagonal(L, axis1=1, axis2=2) < 0, axis=1)
    t, prof = time_profile(z, data.freqs)
    trunc = (
        {"ratio": float(prof.max() / np.median(prof)), "t_s": float(t[np.argmax(prof)])}
        if prof.size
        else {"ratio": float("nan"), "t_s": float("nan")}
    )
    return {
        "noise": float(np.sqrt(r2)),
        "row_residual": a2.mean(axis=(0, 2)),
        "col_residual": a2.mean(axis=(0, 1)),
        "reciprocity": recip,
        "residual_lag1": lag1,
        "L_terms": {
            "constant": float(np.linalg.norm(p["coef"][0]) / a1),
            "quadratic": float(np.linalg.norm(p["coef"][2]) * wb**2 / a1),
        },
        "negative_L_diag": float(np.mean(neg)),
        "truncation": trunc,
    }


def channel_candidates(checks: dict, top: int = 2) -> list[int]:
    """Rows with the largest reciprocity statistic, most suspect first."""
    order = np.argsort(-checks["reciprocity"], kind="stable")
    return [int(i) for i in order[:top]]
