"""Frequency-dependent damping: ``L(ω) = ωC + A₀ + ω̄ (ω/ω̄)² A₂``, ``A₀, A₂`` symmetric.

A quadratic law of ``L(ω)`` about the band's mean line ω̄: it contains structural
damping (``A₂ = 0``), so a tie with it goes to structural damping.
"""

from __future__ import annotations

import numpy as np

from .._linalg import inv
from ..dsm import fit_arrays
from ..model.layout import sym, tri
from ._model import Effect, base_mats, base_x


class FrequencyDependentDamping(Effect):
    """Base model plus constant and quadratic terms of ``L(ω)``."""

    name = "frequency_dependent_damping"
    nests = ("structural_damping",)
    damping = "poly"

    @property
    def n_extra(self) -> int:  # noqa: D102
        return 2 * self.data.nt

    def _wbar(self) -> float:
        return float(self.data.scales.get("wbar", np.mean(self.data.omega)))

    def extra_L(self, X: np.ndarray) -> np.ndarray:
        """``A₀ + ω̄(ω/ω̄)²A₂`` of each draw, shape ``(B, n_freq, n, n)``."""
        d, nt, wb = self.data, self.data.nt, self._wbar()
        sc = d.scales["C"] * wb
        A0 = sym(self.extra(X)[:, :nt] * sc, d.n)
        A2 = sym(self.extra(X)[:, nt:] * sc, d.n)
        q = (d.omega / wb) ** 2
        return A0[:, None] + q[None, :, None, None] * A2[:, None]

    def delta_S(self, X: np.ndarray) -> np.ndarray:  # noqa: D102
        return 1j * self.extra_L(X)

    def extra_jacobian(self, x: np.ndarray, H: np.ndarray) -> np.ndarray:  # noqa: D102
        G = 1j * self.data.scales["C"] * self._wbar() * self.model.sensitivity(H)  # (F, n², T)
        q = (self.data.omega / self._wbar()) ** 2
        return np.concatenate([G, q[:, None, None] * G], axis=-1).reshape(*H.shape, -1)

    def initial(self, xb: np.ndarray) -> list[np.ndarray]:  # noqa: D102
        d, wb = self.data, self._wbar()
        p = fit_arrays(inv(d.H), d.omega, "poly", 2)
        A0, C, A2 = p["coef"]
        sc = d.scales["C"] * wb
        x = np.concatenate([base_x(p["M"], p["K"], C, d), tri(A0) / sc, tri(A2) * wb**2 / sc])
        return [np.concatenate([xb, np.zeros(self.n_extra)]), x]

    def posterior_vars(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        nt, wb = self.data.nt, self._wbar()
        sc = self.data.scales["C"] * wb
        A0 = sym(self.extra(X)[:, :nt] * sc, self.data.n)
        A2 = sym(self.extra(X)[:, nt:] * sc / wb**2, self.data.n)  # coefficient of ω²
        C = base_mats(X, self.data)[2]
        # identify's "poly" layout: L(ω) = Σ_p L_coef[p] ω^p, p = 0, 1, 2.
        return {"L_coef": np.stack([A0, C, A2], axis=1)}

    def L(self, X: np.ndarray) -> np.ndarray:  # noqa: D102
        return super().L(X) + self.extra_L(X)
