"""Mass loading: the exciter's attachment at the excited dof, moving with it.

Column ``j`` of a square FRF matrix is measured with the exciter at dof ``j``, so its
attachment (mass ``m_a``) adds ``−ω²m_a`` to ``S_jj`` for that column only:
``H'_{:,j} = [(S + u e_j e_jᵀ)⁻¹]_{:,j} = H_{:,j} / (1 + u H_jj)`` (Sherman–Morrison) with
``u = s² m_a``. The same mass at every dof at once (all exciters attached during every
measurement) is ``M + m_a I`` and cannot be told from the mass matrix.
"""

from __future__ import annotations

import numpy as np

from ._model import Effect, dsm_starts


class MassLoading(Effect):
    """Base model with an added mass (kg) at the excited dof of each column."""

    name = "mass_loading"

    @property
    def n_extra(self) -> int:  # noqa: D102
        return 1

    def added_mass(self, X: np.ndarray) -> np.ndarray:
        """Added mass of each draw, shape ``(B,)`` (kg)."""
        return self.extra(X)[:, 0] * self.data.scales["M"]

    def observe(self, H: np.ndarray, X: np.ndarray) -> np.ndarray:  # noqa: D102
        u = self.data.s[None, :] ** 2 * self.added_mass(X)[:, None]  # (B, F)
        diag = np.diagonal(H, axis1=2, axis2=3)  # (B, F, n): H_jj
        return H / (1.0 + u[:, :, None] * diag)[:, :, None, :]

    def observe_jvp(self, H: np.ndarray, dH: np.ndarray, x: np.ndarray) -> np.ndarray:  # noqa: D102
        # H'_:j = H_:j / d_j, d_j = 1 + u H_jj: dH'_:j = dH_:j / d_j − H_:j u dH_jj / d_j².
        u = self.data.s**2 * self.added_mass(x[None])[0]  # (F,)
        d = 1.0 + u[:, None] * np.diagonal(H, axis1=1, axis2=2)  # (F, n)
        n = H.shape[-1]
        dd = dH[:, np.arange(n), np.arange(n), :]  # (F, n, P): dH_jj
        return (
            dH / d[:, None, :, None]
            - H[..., None] * (u[:, None, None] * dd / d[..., None] ** 2)[:, None]
        )

    def extra_jacobian(self, x: np.ndarray, H: np.ndarray) -> np.ndarray:  # noqa: D102
        du = self.data.s**2 * self.data.scales["M"]  # ∂u/∂x_extra, (F,)
        u = du * x[-1]
        Hd = np.diagonal(H, axis1=1, axis2=2)  # (F, n)
        d = 1.0 + u[:, None] * Hd
        return (-H * (du[:, None] * Hd / d**2)[:, None, :])[..., None]

    def initial(self, xb: np.ndarray) -> list[np.ndarray]:  # noqa: D102
        # Unload the data for a grid of masses, H_:j = H'_:j / (1 − u H'_jj), and start
        # from the DSM fit of each (inverse of the Sherman–Morrison column update).
        d = self.data
        grid = np.linspace(-0.15, 0.3, 46)
        u = d.s[None, :] ** 2 * (grid * d.scales["M"])[:, None]  # (G, F)
        diag = np.diagonal(d.H, axis1=1, axis2=2)[None]  # (1, F, n)
        Hc = d.H[None] / (1.0 - u[:, :, None] * diag)[:, :, None, :]
        starts = dsm_starts(self, Hc, grid[:, None])
        return [np.concatenate([xb, [0.0]]), *starts]

    def estimate(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        return {"added_mass": self.added_mass(X)}
