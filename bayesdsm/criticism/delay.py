"""Channel delay: one response channel delayed by ``τ`` seconds, ``H_c· → e^{−jωτ} H_c·``.

Seen only through the broken reciprocity of the FRF matrix: a delay common to every
channel multiplies ``H`` by ``e^{−jωτ}``, which to first order adds ``ωτ(K − ω²M)`` to
``L(ω)`` and so passes for damping.
"""

from __future__ import annotations

import numpy as np

from ._model import Effect, dsm_starts

#: Scale of the delay parameter (s).
TAU_SCALE = 1e-3
#: Largest delay searched by the start grid (s).
TAU_MAX = 3e-3


class ChannelDelay(Effect):
    """Base model with row ``c`` of H multiplied by ``exp(−jωτ)``."""

    name = "channel_delay"

    @property
    def n_extra(self) -> int:  # noqa: D102
        return 1

    def _phase(self, tau: np.ndarray) -> np.ndarray:
        """``exp(−jωτ)`` of each delay ``(B,)``: ``(B, n_freq)``."""
        return np.exp(-1j * tau[:, None] * self.data.omega[None])

    def observe(self, H: np.ndarray, X: np.ndarray) -> np.ndarray:  # noqa: D102
        H = H.copy()
        H[:, :, self.location[0], :] *= self._phase(self.extra(X)[:, 0] * TAU_SCALE)[..., None]
        return H

    def observe_jvp(self, H: np.ndarray, dH: np.ndarray, x: np.ndarray) -> np.ndarray:  # noqa: D102
        dH = dH.copy()
        dH[:, self.location[0]] *= self._phase(x[-1:] * TAU_SCALE)[0][:, None, None]
        return dH

    def extra_jacobian(self, x: np.ndarray, H: np.ndarray) -> np.ndarray:  # noqa: D102
        c, w = self.location[0], self.data.omega
        out = np.zeros((*H.shape, 1), dtype=complex)
        row = H[:, c, :] * self._phase(x[-1:] * TAU_SCALE)[0][:, None]
        out[:, c, :, 0] = -1j * w[:, None] * TAU_SCALE * row
        return out

    def initial(self, xb: np.ndarray) -> list[np.ndarray]:  # noqa: D102
        d, c = self.data, self.location[0]
        step = 0.1 / d.omega[-1]  # 0.1 rad of phase at the top line
        grid = np.arange(-TAU_MAX, TAU_MAX + step / 2, step)
        Hc = np.repeat(d.H[None], grid.size, axis=0)
        Hc[:, :, c, :] *= np.exp(1j * grid[:, None] * d.omega[None])[..., None]
        starts = dsm_starts(self, Hc, grid[:, None] / TAU_SCALE)
        return [np.concatenate([xb, [0.0]]), *starts]

    def estimate(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        return {"delay_s": self.extra(X)[:, 0] * TAU_SCALE}
