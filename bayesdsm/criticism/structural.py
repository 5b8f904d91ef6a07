"""Structural (hysteretic) damping: ``S = K − ω²M + jωC + jD`` with ``D`` symmetric.

A frequency-independent part of ``L(ω)``. Over a narrow band it is hard to tell from
viscous damping (``ωC ≈ ω₀C`` there); over a band of a few octaves the line-by-line
likelihood separates them.
"""

from __future__ import annotations

import numpy as np

from .._linalg import inv
from ..dsm import fit_arrays
from ..model.layout import sym, tri
from ._model import Effect, base_x


class StructuralDamping(Effect):
    """Base model plus a symmetric structural damping matrix ``D`` (N/m)."""

    name = "structural_damping"
    damping = "viscous+structural"

    @property
    def n_extra(self) -> int:  # noqa: D102
        return self.data.nt

    def _scale(self) -> float:
        return self.data.scales["C"] * float(self.data.scales.get("wbar", np.mean(self.data.omega)))

    def D(self, X: np.ndarray) -> np.ndarray:
        """Structural damping matrices ``(B, n, n)`` (N/m)."""
        return sym(self.extra(X) * self._scale(), self.data.n)

    def delta_S(self, X: np.ndarray) -> np.ndarray:  # noqa: D102
        return 1j * self.D(X)[:, None]

    def extra_jacobian(self, x: np.ndarray, H: np.ndarray) -> np.ndarray:  # noqa: D102
        G = self.model.sensitivity(H)  # (F, n², T): −H E H per upper-triangle element
        return (1j * self._scale() * G).reshape(*H.shape, -1)

    def initial(self, xb: np.ndarray) -> list[np.ndarray]:  # noqa: D102
        d = self.data
        p = fit_arrays(inv(d.H), d.omega, "viscous+structural", None)
        x_dsm = np.concatenate([base_x(p["M"], p["K"], p["C"], d), tri(p["D"]) / self._scale()])
        return [np.concatenate([xb, np.zeros(self.n_extra)]), x_dsm]

    def posterior_vars(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        return {"D": self.D(X)}

    def L(self, X: np.ndarray) -> np.ndarray:  # noqa: D102
        return super().L(X) + self.D(X)[:, None]
