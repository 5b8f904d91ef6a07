"""The shape of an FRF estimate's errors over lines and elements, for criticism's weights.

Without a given noise, every criticism model weighs its residual by ``1/σ`` with
``σ = r·shape`` and the level ``r`` estimated in that model. For plain ``H`` the shape
is ``|H|`` (relative noise). An H1 :class:`~bayesdsm.testsim.FRFEstimate` knows more:

- ``"estimate"``: with more averages than inputs (``n_effective > n_in``), the H1
  error standard deviation ``σ_oj² = G_vv,o [G_xx⁻¹]_jj / (n_d − n_in)``
  (:meth:`~bayesdsm.testsim.FRFEstimate.std`); ``r`` then comes out near 1.
- ``"range"``: with as many averages as inputs (a roving hammer, one hit per point),
  ``G_vv`` cannot be estimated (``G_vv = 0``). White sensor noise of one level per
  channel over the test (its DAQ range) then gives ``σ_oj(ω)² ∝ P_o [G_xx⁻¹(ω)]_jj``
  with ``P_o`` the channel's mean power spectrum on the lines (``mean G_yy,oo``): the
  force spectrum's dips raise σ, a channel's range scales it.

Measured 2026-12-21 on the free–free chain's roving-hammer test with a 25 % gain on
one channel (``studies/_td_cases.py``, case 9): with the relative shape the base level
is 0.108 (the deep anti-resonances, where the output noise is far above ``r·|H|``,
dominate), and the gain model's K-fold gain is −798 ± 2050 though its gain is right
(1.2507); with the true σ (16 noise realisations) the gain is named (ΔELPD 5.2e6).
"""

from __future__ import annotations

import numpy as np

__all__ = ["estimate_shape", "SHAPES"]

#: Names of the error shapes criticism uses without a given noise (``checks["noise_model"]``).
SHAPES = ("relative", "estimate", "range")


def estimate_shape(est) -> tuple[np.ndarray | None, str]:
    """``(σ shape in the units of est.H, name)``; ``(None, "relative")`` when not an H1 estimate.

    Parameters
    ----------
    est : FRFEstimate
        With ``Gxx``, ``Gyy`` recorded (``method == "H1"``).

    Returns
    -------
    shape : ndarray, shape (n_freq, n_out, n_in), or None
        Positive; its overall scale is arbitrary (the level is estimated).
    name : str
        One of :data:`SHAPES`.
    """
    if est.method != "H1":
        return None, "relative"
    n_in = est.H.shape[2]
    if est.n_effective > n_in:
        sd = est.std()
        if np.all(np.isfinite(sd)) and np.all(sd > 0):
            return sd, "estimate"
    gxx_inv = np.real(np.einsum("kjj->kj", np.linalg.inv(est.Gxx)))  # (F, n_in)
    power = np.mean(np.real(np.einsum("koo->ko", est.Gyy)), axis=0)  # (n_out,)
    shape = np.sqrt(np.maximum(power[None, :, None] * gxx_inv[:, None, :], 0.0))
    if not (np.all(np.isfinite(shape)) and np.all(shape > 0)):
        return None, "relative"
    return shape, "range"
