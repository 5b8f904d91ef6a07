"""Channel gain: one response channel scaled by a real factor ``g`` (measured/true).

A reversed polarity is ``g = −1``. Only the reciprocity of the FRF matrix reveals a
single channel's gain (a gain common to all channels is a rescaling of M, K, C and
cannot be seen in H); the start of the fit is the median ratio ``H_cj / H_jc``.
"""

from __future__ import annotations

import numpy as np

from ._model import Effect, dsm_starts


def reciprocity_ratio(H: np.ndarray, c: int) -> np.ndarray:
    """``H_cj / H_jc`` for ``j ≠ c``, shape ``(n_freq, n − 1)`` complex."""
    others = [j for j in range(H.shape[-1]) if j != c]
    return H[:, c, others] / H[:, others, c]


class ChannelGain(Effect):
    """Base model with row ``c`` of H multiplied by ``g``."""

    name = "channel_gain"

    @property
    def n_extra(self) -> int:  # noqa: D102
        return 1

    def observe(self, H: np.ndarray, X: np.ndarray) -> np.ndarray:  # noqa: D102
        H = H.copy()
        H[:, :, self.location[0], :] *= self.extra(X)[:, 0][:, None, None]
        return H

    def observe_jvp(self, H: np.ndarray, dH: np.ndarray, x: np.ndarray) -> np.ndarray:  # noqa: D102
        dH = dH.copy()
        dH[:, self.location[0]] *= x[-1]
        return dH

    def extra_jacobian(self, x: np.ndarray, H: np.ndarray) -> np.ndarray:  # noqa: D102
        out = np.zeros((*H.shape, 1), dtype=complex)
        out[:, self.location[0], :, 0] = H[:, self.location[0], :]
        return out

    def initial(self, xb: np.ndarray) -> list[np.ndarray]:  # noqa: D102
        d, c = self.data, self.location[0]
        g0 = float(np.median(reciprocity_ratio(d.H, c).real))
        g0 = g0 if abs(g0) > 1e-3 else 1.0
        Hc = d.H.copy()
        Hc[:, c, :] /= g0
        return [np.concatenate([xb, [g0]]), *dsm_starts(self, Hc[None], np.array([[g0]]), 1)]

    def estimate(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        return {"gain": self.extra(X)[:, 0].copy()}
