"""Mass normalisation of a fitted row or column at its driving point."""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

from .model import ModalFit, ModalModel


def mass_normalise(
    fit: ModalFit, drive: Hashable, *, points: Sequence[Hashable] | None = None
) -> ModalModel:
    """Mode shapes ``φ_r(j)`` from a row or column ``ψ_r(d, j) = φ_r(d) φ_r(j)``.

    A row measured with the response at point ``d`` (roving hammer) or a column excited
    at ``d`` (roving sensor) holds one residue per point; at the driving point
    ``ψ_r(d, d) = φ_r(d)²``, so ``φ_r(j) = ψ_r(d, j) / √ψ_r(d, d)``. The shapes are
    mass-normalised (``φᵀMφ = I``) in the units of the residues (receptance: 1/√kg).
    Each shape carries the sign that makes ``φ_r(d) > 0``.

    Parameters
    ----------
    fit : ModalFit
        A fit of one row or column: ``residues`` of shape (n_modes, n_points),
        (n_modes, 1, n_points) or (n_modes, n_points, 1).
    drive : hashable
        The driving point: an element of ``points``, or an index when ``points`` is None.
    points : sequence of hashable, optional
        Point ids of the elements, in order.

    Returns
    -------
    ModalModel
        ``scalable[r]`` is False for a mode whose driving-point residue is not positive
        (a mode the drive does not excite, or a sign error in the data); its shape is 0.
    """
    if not isinstance(fit, ModalFit):
        raise TypeError(f"fit must be a ModalFit (from fit_modes); received {type(fit).__name__}")
    psi = fit.residues
    if psi.ndim == 3 and 1 in psi.shape[1:]:
        psi = psi.reshape(psi.shape[0], -1)
    if psi.ndim != 2:
        raise ValueError(
            "fit must be of one row or column (residues (n_modes, n_points)); received "
            f"residues of shape {fit.residues.shape}"
        )
    probe = ModalModel(fit.natural_hz, fit.zeta, np.zeros(psi.shape), points)
    psi_dd = psi[:, probe.index(drive, "drive")]
    ok = psi_dd > 0
    phi = np.where(ok[:, None], psi / np.sqrt(np.where(ok, psi_dd, 1.0))[:, None], 0.0)
    return ModalModel(fit.natural_hz, fit.zeta, phi, probe.points, ok)
