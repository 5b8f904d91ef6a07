"""Result types of the modal layer: a fitted modal model and a mass-normalised one.

Both describe real (classically damped) modes with poles shared by every element::

    H_ij(ω) = Σ_r ψ_r(i, j) / (Ω_r² − ω² + 2jζ_r Ω_r ω)

(receptance, ``exp(+jωt)``; ``Ω_r = 2π f_r``). ``ψ_r(i, j)`` is the residue (modal
constant) in receptance units times (rad/s)², i.e. 1/kg; in pole–residue form each mode
is ``A_r/(jω − λ_r) + A_r*/(jω − λ_r*)`` with ``λ_r = −σ_r + jω_d``,
``ω_d = Ω_r √(1 − ζ_r²)``, ``σ_r = ζ_r Ω_r`` and ``A_r = ψ_r / (2jω_d)``.
For mass-normalised shapes ``φ_r`` (``φᵀMφ = I``), ``ψ_r(i, j) = φ_r(i) φ_r(j)``.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass

import numpy as np

from .. import _validate as v
from ._basis import design, jw_power


@dataclass(frozen=True)
class ModalFit:
    """Shared poles and residues fitted to measured elements (:func:`bayesdsm.modal.fit_modes`).

    Attributes
    ----------
    natural_hz : ndarray, shape (n_modes,)
        Undamped natural frequencies ``f_r = Ω_r / 2π`` in Hz.
    zeta : ndarray, shape (n_modes,)
        Viscous damping ratios ``ζ_r``.
    residues : ndarray, shape (n_modes, *elements)
        Real receptance residues ``ψ_r`` (1/kg) of each measured element; ``elements`` is
        the shape of one line of the data (``(n_points,)`` for a row or column given as a
        2-D array, ``(n_out, n_in)`` for 3-D data).
    lower, upper : ndarray, shape elements
        Residual terms of each element: ``lower`` is a mass line, receptance
        ``−lower/ω²`` (1/kg; the constant accelerance of modes below the band);
        ``upper`` a constant receptance (m/N; modes above the band).
    kind : str
        The quantity fitted (``"receptance"``, ``"mobility"``, ``"accelerance"``); the
        model of that quantity is ``(jω)^p`` times the receptance above (p = 0, 1, 2).
        The residues do not depend on it.
    rel_residual : float
        ``‖w (H − Ĥ)‖ / ‖w H‖`` over every line and element, with the line weights ``w``.
    weights : ndarray, shape (n_freq,)
        Line weights of the fit: ``1 / RMS over elements of |H|``.
    nfev : int
        Evaluations of the pole least squares.
    """

    natural_hz: np.ndarray
    zeta: np.ndarray
    residues: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    kind: str
    rel_residual: float
    weights: np.ndarray
    nfev: int

    @property
    def sigma(self) -> np.ndarray:
        """Decay rates ``σ_r = ζ_r Ω_r`` (1/s), shape (n_modes,)."""
        return 2 * np.pi * self.natural_hz * self.zeta

    @property
    def poles(self) -> np.ndarray:
        """Complex poles ``λ_r = −σ_r + jΩ_r√(1 − ζ_r²)`` (rad/s), shape (n_modes,)."""
        wr = 2 * np.pi * self.natural_hz
        return -self.sigma + 1j * wr * np.sqrt(1 - self.zeta**2)

    def response(self, freqs: np.ndarray) -> np.ndarray:
        """The fitted model of the measured elements in ``kind``, shape (n_freq, *elements)."""
        f = v.freqs(freqs)
        w = 2 * np.pi * f
        B = design(self.natural_hz, self.zeta, w, v.KIND_POWER[self.kind])
        n = self.natural_hz.size
        x = np.concatenate(
            [self.residues.reshape(n, -1), self.lower.reshape(1, -1), self.upper.reshape(1, -1)]
        )
        return (B @ x).reshape(f.size, *self.residues.shape[1:])


@dataclass(frozen=True)
class ModalModel:
    """Mass-normalised real modes of a structure at a set of points.

    Attributes
    ----------
    natural_hz : ndarray, shape (n_modes,)
        Undamped natural frequencies in Hz.
    zeta : ndarray, shape (n_modes,)
        Damping ratios.
    shapes : ndarray, shape (n_modes, n_points)
        Mass-normalised mode shapes ``φ_r(j)`` (1/√kg); a row of zeros for a mode that
        could not be scaled.
    points : tuple or None
        Point ids (any hashable, e.g. node numbers or :class:`bayesdsm.io.Dof`) of the
        columns of ``shapes``; ``None``: the points are the indices ``0 … n_points−1``.
    scalable : ndarray of bool, shape (n_modes,) or None
        Which modes were scaled (:func:`bayesdsm.modal.mass_normalise`); ``None``: all.
    """

    natural_hz: np.ndarray
    zeta: np.ndarray
    shapes: np.ndarray
    points: tuple[Hashable, ...] | None = None
    scalable: np.ndarray | None = None

    def __post_init__(self) -> None:
        fr = v.numeric_array(self.natural_hz, "natural_hz", ndim=1, real=True)
        z = v.numeric_array(self.zeta, "zeta", shape=fr.shape, real=True)
        phi = v.numeric_array(self.shapes, "shapes", ndim=2, real=True)
        if phi.shape[0] != fr.size:
            raise ValueError(
                f"shapes must have one row per mode ({fr.size}); received shape {phi.shape}"
            )
        if self.points is not None:
            pts = tuple(self.points)
            if len(pts) != phi.shape[1] or len(set(pts)) != len(pts):
                raise ValueError(
                    f"points must name the {phi.shape[1]} columns of shapes once each; "
                    f"received {pts!r:.120}"
                )
            object.__setattr__(self, "points", pts)
        for name, arr in (("natural_hz", fr), ("zeta", z), ("shapes", phi)):
            object.__setattr__(self, name, arr)

    @property
    def sigma(self) -> np.ndarray:
        """Decay rates ``σ_r = ζ_r Ω_r`` (1/s), shape (n_modes,)."""
        return 2 * np.pi * self.natural_hz * self.zeta

    @property
    def n_points(self) -> int:
        """Number of points (columns of ``shapes``)."""
        return self.shapes.shape[1]

    def index(self, point: Hashable, name: str = "point") -> int:
        """Column of ``shapes`` of a point id (an index when ``points`` is None)."""
        if self.points is None:
            return v.index(point, self.n_points, name)
        try:
            return self.points.index(point)
        except ValueError:
            raise ValueError(f"{name} must be one of the model's points; received {point!r}") from None

    def indices(self, points: object, name: str = "points") -> np.ndarray:
        """Columns of several point ids (all points for ``None``), as an int array."""
        if points is None:
            return np.arange(self.n_points)
        return np.array([self.index(p, name) for p in points], dtype=int)

    def with_poles(
        self, natural_hz: np.ndarray | None = None, zeta: np.ndarray | None = None
    ) -> ModalModel:
        """The same shapes with other natural frequencies and/or damping ratios."""
        return ModalModel(
            self.natural_hz if natural_hz is None else natural_hz,
            self.zeta if zeta is None else zeta,
            self.shapes,
            self.points,
            self.scalable,
        )


def kind_factor(freqs: np.ndarray, kind: str) -> np.ndarray:
    """``(jω)^p`` of ``kind`` on the lines ``freqs`` (Hz), exact ``−ω²`` for accelerance."""
    return jw_power(2 * np.pi * freqs, v.KIND_POWER[v.choice("kind", kind, v.KINDS)])
