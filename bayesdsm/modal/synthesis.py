"""Synthesis of any FRF element of a mass-normalised modal model."""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from ._basis import terms
from .model import ModalModel, kind_factor


def modal_terms(natural_hz: np.ndarray, zeta: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """Modal receptance terms ``D_r(ω) = 1 / (Ω_r² − ω² + 2jζ_rΩ_rω)``.

    Parameters
    ----------
    natural_hz, zeta : ndarray, shape (n_modes,)
        Natural frequencies (Hz) and damping ratios.
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.

    Returns
    -------
    ndarray, complex, shape (n_freq, n_modes)
        In s² (multiply by a residue in 1/kg for m/N).
    """
    fr = v.numeric_array(natural_hz, "natural_hz", ndim=1, real=True)
    z = v.numeric_array(zeta, "zeta", shape=fr.shape, real=True)
    return terms(fr, z, 2 * np.pi * v.freqs(freqs))


def synthesise(
    model: ModalModel,
    freqs: np.ndarray,
    rows: object = None,
    cols: object = None,
    *,
    kind: str = "receptance",
) -> np.ndarray:
    """FRF matrix ``H[k, a, b] = (jω_k)^p Σ_r φ_r(rows[a]) φ_r(cols[b]) D_r(ω_k)``.

    Parameters
    ----------
    model : ModalModel
        Mass-normalised modes (e.g. :func:`bayesdsm.modal.mass_normalise`).
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.
    rows, cols : sequence of point ids, optional
        Response and excitation points (``model.points``, or indices when it is None);
        default every point.
    kind : {"receptance", "mobility", "accelerance"}
        ``p = 0, 1, 2``.

    Returns
    -------
    ndarray, complex, shape (n_freq, n_rows, n_cols)
        Reciprocal by construction; ``exp(+jωt)``. Only the modes of the model: no
        residual terms.
    """
    if not isinstance(model, ModalModel):
        raise TypeError(f"model must be a ModalModel; received {type(model).__name__}")
    f = v.freqs(freqs)
    r, c = model.indices(rows, "rows"), model.indices(cols, "cols")
    fac = kind_factor(f, kind)
    Dm = terms(model.natural_hz, model.zeta, 2 * np.pi * f)
    H = np.einsum("ra,kr,rb->kab", model.shapes[:, r], Dm, model.shapes[:, c])
    return H if kind == "receptance" else fac[:, None, None] * H
