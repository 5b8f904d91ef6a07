"""One preparation step for a measured FRF matrix, shared by every entry point.

:func:`prepare` checks ``H``, ``freqs``, ``kind`` and ``noise``, converts the data and
its noise to receptance, checks that there are enough lines for the model fitted and
(where the caller inverts ``H``) that no line is singular, and returns a
:class:`Measurement`. :func:`bayesdsm.dsm`, :func:`bayesdsm.identify`,
:func:`bayesdsm.criticize`, :func:`bayesdsm.diagnose` and :func:`bayesdsm.advise_dofs`
call it first, so that they reject the same bad input with the same message, before
any work. Every check raises ``ValueError`` or ``TypeError`` naming the argument and
what was received.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate as v
from .types import basis

__all__ = ["Measurement", "prepare", "min_lines", "damping_count"]


@dataclass(frozen=True, eq=False)
class Measurement:
    """A validated FRF matrix, its receptance and its noise (see :func:`prepare`).

    Attributes
    ----------
    H : ndarray, shape (n_freq, n_out, n_in), complex128
        The measured FRF in the units of ``kind``, as given (validated, not copied when
        already complex128).
    receptance : ndarray, shape (n_freq, n_out, n_in), complex128
        ``H / (jω)^p`` in m/N (``H`` itself for ``kind="receptance"``).
    freqs : ndarray, shape (n_freq,)
        Lines in Hz, strictly increasing, > 0.
    omega : ndarray, shape (n_freq,)
        ``2π·freqs`` in rad/s.
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``.
    power : int
        ``p`` of ``H = (jω)^p · H_receptance``: 0, 1 or 2.
    noise_std : ndarray, shape (n_freq, n_out, n_in), or None
        Absolute complex standard deviation of each element of the receptance (m/N):
        the given standard deviations divided by ``ω^p``. ``None`` when ``noise=None``
        (unknown; the entry point estimates or samples it).
    noise_level : float or None
        The relative level ``r`` when ``noise`` was a float (then
        ``noise_std = r·|H| / ω^p = r·|H_receptance|``), else ``None``.
    """

    H: np.ndarray
    receptance: np.ndarray
    freqs: np.ndarray
    omega: np.ndarray
    kind: str
    power: int
    noise_std: np.ndarray | None
    noise_level: float | None

    @property
    def n_freq(self) -> int:
        """Number of lines."""
        return int(self.freqs.size)

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_freq, n_out, n_in)``."""
        return self.H.shape

    def noise_template(self) -> np.ndarray:
        """The noise's standard deviations, or ``|H_receptance|`` when they are unknown.

        ``|H_receptance|`` is the shape of a relative noise ``s·|H|`` of unknown level
        ``s``, the reading of ``noise=None`` by :func:`bayesdsm.identify`.

        Raises
        ------
        ValueError
            If the noise is unknown and ``H`` has exactly zero elements (a relative
            noise there would have zero variance).
        """
        if self.noise_std is not None:
            return self.noise_std
        if np.any(self.receptance == 0):
            raise ValueError("H has exactly zero elements: pass noise explicitly (an array)")
        return np.abs(self.receptance)

    def describe_noise(self) -> str:
        """One line saying how the noise was given (for provenance attributes)."""
        if self.noise_std is None:
            return "estimated: std = noise_scale * |H|"
        if self.noise_level is not None:
            return f"relative: std = {self.noise_level!r} * |H|"
        return "absolute standard deviations (array)"


def damping_count(model: str, order: int | None) -> int:
    """Number ``P`` of damping coefficients per element of a (validated) damping model.

    ``viscous`` and ``structural`` 1, ``viscous+structural`` 2, ``poly`` ``order + 1``.
    """
    return int(basis(np.ones(1), model, order).shape[1])


def min_lines(n_damping: int) -> int:
    """Fewest lines a model with ``n_damping`` damping coefficients per element needs.

    ``n_damping + 2``: the number of real coefficients of one element of
    ``S(ω) = K − ω²M + jL(ω)`` (``K``, ``M`` and the ``P`` coefficients of ``L``). With
    that many lines both per-element regressions of the seed's pipeline keep residual
    degrees of freedom, ``n_freq − P ≥ 2`` for ``Imag S`` on the damping basis (Eq. 4)
    and ``n_freq − 2 ≥ P ≥ 1`` for ``Real S`` on ``1, −ω²`` (Eq. 14), so that the
    residual variance behind ``DSMResult.coef_cov`` and a likelihood's noise level are
    estimable rather than fitted to zero.
    """
    return int(n_damping) + 2


def prepare(
    H: object,
    freqs: object,
    *,
    kind: object = "receptance",
    noise: object = None,
    n_damping: int | None = 1,
    square: bool = True,
    nonsingular: bool = True,
) -> Measurement:
    """Validate a measured FRF matrix and its noise; convert both to receptance.

    Parameters
    ----------
    H : array_like, shape (n_freq, n_out, n_in), complex
        Measured FRF, ``H[k, i, j]`` the response at dof ``i`` to a unit force at dof
        ``j`` on line ``k``, convention ``exp(+jωt)``.
    freqs : array_like, shape (n_freq,)
        Lines in Hz, strictly increasing, > 0.
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``: m/N, (m/s)/N, (m/s²)/N; ``H_receptance = H / (jω)^p``, p = 0, 1, 2.
    noise : None, float or array_like
        ``None``: unknown. A float ``r``: complex noise of standard deviation ``r·|H|``
        on every line and element (real and imaginary parts each ``r·|H|/√2``). An
        array broadcastable to ``H``: absolute standard deviations in the units of
        ``kind``. Converted to receptance by dividing by ``ω^p``.
    n_damping : int or None
        Damping coefficients per element of the richest model the caller fits
        (:func:`damping_count`); at least :func:`min_lines` ``(n_damping)`` lines are
        required. ``None``: no model is fitted, no line count is required.
    square : bool
        Require ``n_out == n_in``.
    nonsingular : bool
        Reject a receptance that is singular on some line (for callers that invert it).

    Returns
    -------
    Measurement

    Raises
    ------
    TypeError
        ``H`` not a complex array, ``freqs`` not real, ``kind`` or ``noise`` of a wrong
        type.
    ValueError
        ``H`` not 3-D, empty, not square (where required) or not finite; ``freqs`` not
        1-D, not finite, not > 0, not strictly increasing or not one per line; an
        unknown ``kind``; ``noise`` not finite and > 0 or not broadcastable to ``H``;
        fewer lines than :func:`min_lines`; a singular line (where rejected).
    """
    Hm = v.frf(H, square=square)
    f = v.freqs(freqs, Hm.shape[0])
    kind = v.choice("kind", kind, v.KINDS)
    p = v.KIND_POWER[kind]
    sd = v.noise_spec(noise, Hm)
    level = float(noise) if sd is not None and np.isscalar(noise) else None
    if n_damping is not None and f.size < min_lines(n_damping):
        need = min_lines(n_damping)
        raise ValueError(
            f"freqs has {f.size} line(s): too few; a model with {n_damping} damping "
            f"coefficient(s) per element and K, M needs at least {need}"
        )
    w = v.omega(f)
    Hr = v.to_receptance(Hm, f, kind)
    if nonsingular:
        v.nonsingular(Hr, f)
    if sd is not None:
        sd = sd / (w**p)[:, None, None]
    return Measurement(
        H=Hm,
        receptance=Hr,
        freqs=f,
        omega=w,
        kind=kind,
        power=p,
        noise_std=sd,
        noise_level=level,
    )
