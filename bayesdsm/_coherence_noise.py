"""H1 error variances of a measured FRF matrix from its multiple coherence.

Files exported by a test system (an :class:`bayesdsm.io.FRFData` read from them) carry
the FRF, the multiple coherence ``γ²_o`` of each response with all references and the
number of averages ``n_d``, but not the spectra ``G_xx`` and ``G_yy`` the H1 error
covariance needs (:meth:`bayesdsm.testsim.FRFEstimate.row_covariance`:
``E|δH_oj|² = G_vv,o [G_xx⁻¹]_jj / n_d``, ``G_vv,o = (1 − γ²_o) G_yy,oo``).

With uncorrelated references of equal spectra, ``G_xx = g I``, the response spectrum is
``G_yy,oo = g ‖H_o‖² + G_vv,o`` (``‖H_o‖²`` the squared norm of row ``o``), so that
``G_vv,o = g ‖H_o‖² (1 − γ²_o) / γ²_o`` and

    σ²_oj = (1 − γ²_o) / γ²_o · ‖H_o‖² / n_d,

the same for every reference ``j`` of row ``o``, with ``g`` gone. For one reference it is
the textbook SISO result ``var Ĥ = (1 − γ²) |H|² / (γ² n_d)`` (Bendat & Piersol, Random
Data, §9.2). References of unequal levels scale column ``j`` by ``g_j``-ratios this
reading cannot see; :func:`bayesdsm.identify` samples one overall scale of it, which
also absorbs the overlap (overlapped segments are not ``n_d`` independent averages).
"""

from __future__ import annotations

import numpy as np

__all__ = ["COHERENCE_CEILING", "coherence_variance"]

#: Coherences above this are read as it: exported coherences are rounded (1.0 on the
#: lines of a clean resonance), and ``1 − γ² = 0`` would claim an exact line.
COHERENCE_CEILING = 1.0 - 1e-6


def coherence_variance(H: np.ndarray, coherence: np.ndarray, n_averages: int) -> np.ndarray:
    """``σ²_oj = (1 − γ²_o)/γ²_o · ‖H_o‖² / n_d`` of every element (see the module).

    Parameters
    ----------
    H : ndarray, shape (n_freq, n_out, n_in), complex
        The H1 estimate, in any units (σ² is in their square).
    coherence : ndarray, shape (n_freq, n_out)
        Multiple coherence of each response with all references, in [0, 1]; values
        above :data:`COHERENCE_CEILING` are read as it.
    n_averages : int
        Averages of the estimate (≥ 1).

    Returns
    -------
    ndarray, shape (n_freq, n_out, n_in), float
        Complex error variance ``E|δH_oj|²`` (real and imaginary parts half each).

    Raises
    ------
    ValueError
        ``coherence`` is 0 on some line and output (no response correlated with the
        references: the FRF there is not measured).
    """
    coh = np.minimum(np.asarray(coherence, dtype=float), COHERENCE_CEILING)
    if np.any(coh <= 0.0):
        k, o = np.argwhere(coh <= 0.0)[0]
        raise ValueError(
            f"coherence is 0 at line {k}, output {o}: that response is not correlated with "
            "the references there, so H is not measured; drop those lines (band=)"
        )
    row_power = np.sum(np.abs(H) ** 2, axis=2)  # ‖H_o‖², (n_freq, n_out)
    var = (1.0 - coh) / coh * row_power / float(n_averages)
    return np.broadcast_to(var[:, :, None], H.shape).copy()
