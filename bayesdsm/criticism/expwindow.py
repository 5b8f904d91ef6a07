"""Exponential window: records multiplied by ``exp(−t/τ)`` that the analysis does not know.

The windowed FRF is exactly ``H(s)`` at ``s = 1/τ + jω``: the FRF of the viscous system
``(M, C + 2M/τ, K + C/τ + M/τ²)``. So from H alone every ``τ`` explains the data exactly
as well as the base model does (ΔELPD = 0 by construction, never named): what the data
fix is only a bound. A passive structure has ``C ⪰ 0``, so the fitted (apparent) damping
``C_a = C + 2σM`` limits ``σ = 1/τ`` to ``σ ≤ σ_max = λ_min(M⁻¹C_a)/2`` (the smallest
generalised eigenvalue of ``(C_a, M)``): ``τ ≥ τ_min = 1/σ_max``. That bound is the
estimate ``tau_s``; the interval is ``[τ_min's 5 % quantile, ∞)``. With ``τ`` known
(``settings={"exponential_window_tau_s": τ}``, or an ``FRFEstimate`` whose response window
was exponential) the models are evaluated at ``s = 1/τ + jω`` and the structure's own
``M, K, C`` are identified.
"""

from __future__ import annotations

import numpy as np

from ._model import Effect, base_mats


class ExponentialWindow(Effect):
    """The base model read as a structure seen through an exponential window.

    Its parameters are the base model's (the apparent ``M, K, C``): every window
    ``σ ≤ σ_max`` maps them to the passive structure ``(M, K − σC + σ²M, C − 2σM)`` with
    the same H, so nothing is fitted beyond the base model.
    """

    name = "exponential_window"

    def sigma_max(self, X: np.ndarray) -> np.ndarray:
        """Largest ``σ`` that leaves ``C_a − 2σM`` PSD, ``(B,)`` (0 if ``C_a`` is not PD)."""
        M, _, C = base_mats(X, self.data)
        lam_m, U = np.linalg.eigh(M)
        ok = lam_m.min(axis=1) > 0
        # M^(-1/2) C M^(-1/2) has the generalised eigenvalues of (C, M).
        R = U / np.sqrt(np.where(ok[:, None], lam_m, 1.0))[:, None, :]
        lam = np.linalg.eigvalsh(np.swapaxes(R, 1, 2) @ C @ R).min(axis=1)
        return np.where(ok, np.maximum(0.5 * lam, 0.0), 0.0)

    def estimate(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        smax = self.sigma_max(X)
        with np.errstate(divide="ignore"):
            return {"tau_s": np.where(smax > 0, 1.0 / np.maximum(smax, 1e-300), np.inf)}
