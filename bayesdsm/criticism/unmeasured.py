"""Unmeasured mode: a dof outside the measured set, condensed onto the measured ones.

A hidden dof ``h`` with ``s_hh(s) = K_hh + s²M_hh + sC_hh``, coupled by ``K_ah + sC_ah``,
leaves on the measured dofs the Schur complement

    S_eff(s) = S(s) − (b + s d)(b + s d)ᵀ / (1 + s²/Ω² + 2ζ s/Ω),

with ``b = K_ah/√K_hh``, ``d = C_ah/√K_hh``, ``Ω = √(K_hh/M_hh)`` and
``2ζ/Ω = C_hh/K_hh``: exact for one hidden dof. ``frequency_hz = Ω/2π`` is the hidden
dof's frequency with the measured dofs held fixed (the pole of ``S_eff``).
"""

from __future__ import annotations

import numpy as np

from .._linalg import inv
from ._model import Effect, base_x, sumsq

ZETA_GRID = (0.01, 0.04)


class UnmeasuredMode(Effect):
    """Base model condensed with one hidden dof (parameters ``b``, ``d``, ``ln Ω``, ``ln ζ``)."""

    name = "unmeasured_mode"

    @property
    def n_extra(self) -> int:  # noqa: D102
        return 2 * self.data.n + 2

    def _parts(self, X: np.ndarray):
        d, n = self.data, self.data.n
        e = self.extra(X)
        b = e[:, :n] * np.sqrt(d.scales["K"])
        dd = e[:, n : 2 * n] * d.scales["C"] / np.sqrt(d.scales["K"])
        return b, dd, np.exp(np.clip(e[:, 2 * n], -50, 50)), np.exp(np.clip(e[:, 2 * n + 1], -50, 50))

    def condensed(self, X: np.ndarray) -> np.ndarray:
        """The condensation term ``(b + sd)(b + sd)ᵀ/den``, shape ``(B, F, n, n)``."""
        b, dd, Om, z = self._parts(X)
        s = self.data.s[None, :, None]
        v = b[:, None, :] + s * dd[:, None, :]  # (B, F, n)
        den = 1.0 + s[..., 0] ** 2 / Om[:, None] ** 2 + 2 * z[:, None] * s[..., 0] / Om[:, None]
        return v[..., :, None] * v[..., None, :] / den[..., None, None]

    def delta_S(self, X: np.ndarray) -> np.ndarray:  # noqa: D102
        return -self.condensed(X)

    def initial(self, xb: np.ndarray) -> list[np.ndarray]:  # noqa: D102
        # For each (Ω, ζ) on a grid, S_data ≈ K + s²M + sC − R/den is linear in the real
        # symmetric K, M, C, R (a DSM regression); b is R's leading eigenvector.
        d, n = self.data, self.data.n
        S = inv(d.H)
        s = d.s
        Om = np.geomspace(d.omega[0], d.omega[-1], 48)
        starts, X = [], []
        Y = np.concatenate([S.real, S.imag]).reshape(2 * s.size, n * n)
        for z in ZETA_GRID:
            den = 1.0 + s[None] ** 2 / Om[:, None] ** 2 + 2 * z * s[None] / Om[:, None]  # (G, F)
            cols = [
                np.ones_like(den),
                np.broadcast_to(s**2, den.shape),
                np.broadcast_to(s, den.shape),
                -1.0 / den,
            ]
            A = np.stack([np.concatenate([c.real, c.imag], axis=1) for c in cols], axis=2)
            coef = np.linalg.pinv(A) @ Y  # (G, 4, n*n)
            for g in range(Om.size):
                Kg, Mg, Cg, Rg = (coef[g, i].reshape(n, n) for i in range(4))
                lam, V = np.linalg.eigh(0.5 * (Rg + Rg.T))
                bvec = np.sqrt(max(lam[-1], 1e-12 * d.scales["K"])) * V[:, -1]
                X.append(
                    np.concatenate(
                        [
                            base_x(Mg, Kg, Cg, d),
                            bvec / np.sqrt(d.scales["K"]),
                            np.zeros(n),
                            [np.log(Om[g]), np.log(z)],
                        ]
                    )
                )
        X = np.array(X)
        cost = sumsq(self, X)
        cost[~np.isfinite(cost)] = np.inf
        for i in np.argsort(cost)[:3]:
            starts.append(X[i])
        return starts

    def estimate(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        return {"frequency_hz": self._parts(X)[2] / (2 * np.pi)}

    def posterior_vars(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        b, dd, Om, z = self._parts(X)
        return {"frequency_hz": Om / (2 * np.pi), "hidden_zeta": z, "coupling_b": b, "coupling_d": dd}
