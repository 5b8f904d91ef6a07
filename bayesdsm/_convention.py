"""Do the data look like a passive receptance in ``exp(+jωt)``? The sign and unit test.

For a passive, lightly damped structure the receptance ``H = (K − ω²M + jL)⁻¹`` has a
dynamic stiffness ``S = H⁻¹`` with two properties that hold on (almost) every line,
whatever the number of modes or unmeasured dofs (a reduced ``S`` is a Schur complement
of the full one and keeps both):

1. *Passivity*: ``Imag S = L`` is positive semidefinite, so ``tr Imag S ≥ 0``.
2. *Light damping*: ``‖Real S‖_F > ‖Imag S‖_F`` (the stiffness and inertia ``K − ω²M``
   dominate ``L``) except in the half-power bands of the resonances of ``S``, a
   fraction of the band of the order of the damping ratio.

Mistakes change ``S`` by a factor per line. Conjugation (the ``exp(−jωt)`` convention or
a conjugated cross-spectrum) of a receptance or accelerance flips ``Imag S``; so does an
even error of the kind, accelerance read as receptance (``S → −S/ω²``) or the reverse
(``S → −ω²S``): property 1 fails on most lines. An odd error of the kind, mobility read
as receptance (``S → S/(jω)``: ``Real`` and ``Imag`` swap) or receptance as mobility,
accelerance as mobility and so on: property 2 fails on most lines. (A conjugated
mobility gives ``S → −conj S``, which keeps both; :func:`bayesdsm.diagnose` checks the
sign of the mass for it.)

The test votes per line, so a few noisy lines (a noisy low band) cannot outvote the
bulk of the band: each line votes with the sign of ``tr Imag S``, weighted, when the
noise is known, by its reliability ``min(1, |tr Imag S| / (2 sd))`` with ``sd`` the
first-order standard deviation of ``tr Imag S`` (:func:`bayesdsm.propagation.dsm_var`),
so that a line whose sign noise could have made weighs less. The data are flagged when
the weighted mean sign is below ``-PASSIVE_VOTE``, or when more than ``SWAP_FRACTION`` of
the lines have ``‖Imag S‖ > ‖Real S‖`` while the passivity vote is below
``SWAP_PASSIVE``. A heavily damped structure (damping ratios of order 1) fails property
2 legitimately but stays passive, so it passes. Not seen: an odd kind error on a band
lying wholly above the resonances (``Imag S`` of the swapped data is then positive too).
"""

from __future__ import annotations

import warnings

import numpy as np

from .errors import ConventionWarning
from .propagation import dsm_var

__all__ = ["convention", "warn_convention", "PASSIVE_VOTE", "SWAP_FRACTION", "SWAP_PASSIVE"]

#: The data look active when the reliability-weighted mean sign of ``tr Imag S`` is below
#: minus this (good data: near +1; noise-only lines average to 0).
PASSIVE_VOTE = 0.25
#: ... or look of another kind when more than this fraction of lines is damping-dominated
#: and the passivity vote is below ``SWAP_PASSIVE``: an odd kind error turns
#: ``K − ω²M`` into ``Imag S``, whose sign changes at the resonances, while a genuinely
#: heavily damped structure stays passive on every line.
SWAP_FRACTION = 0.5
SWAP_PASSIVE = 0.5


def convention(
    S: np.ndarray, sigma: np.ndarray | None = None
) -> tuple[float, float, np.ndarray, str | None]:
    """Votes of the sign and unit test on a dynamic stiffness.

    Parameters
    ----------
    S : ndarray, shape (n_freq, n, n), complex
        ``H⁻¹`` of the receptance (N/m) on the lines where it exists.
    sigma : ndarray, shape (n_freq, n, n), optional
        Complex standard deviations of the receptance's elements (m/N); ``None``: every
        line votes with weight 1.

    Returns
    -------
    vote : float
        Weighted mean of ``sign(tr Imag S)`` in [−1, 1] (≈ +1 for a passive receptance).
    swapped : float
        Fraction of lines with ``‖Imag S‖_F > ‖Real S‖_F``.
    per_dof : ndarray, shape (n,)
        The same weighted vote for each ``Imag S_ii``.
    problem : str or None
        One sentence naming what the data look like, or ``None`` when they pass.
    """
    t = np.trace(S.imag, axis1=-2, axis2=-1)
    d = np.diagonal(S.imag, axis1=-2, axis2=-1)
    if sigma is None:
        w = np.ones_like(t)
        wd = np.ones_like(d)
    else:
        var = dsm_var(S, sigma**2)
        vd = np.diagonal(var, axis1=-2, axis2=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.minimum(1.0, np.abs(t) / (2.0 * np.sqrt(vd.sum(axis=-1))))
            wd = np.minimum(1.0, np.abs(d) / (2.0 * np.sqrt(vd)))
        w, wd = np.nan_to_num(w, nan=0.0), np.nan_to_num(wd, nan=0.0)
    vote = float(np.sum(w * np.sign(t)) / np.sum(w)) if np.sum(w) > 0 else 1.0
    tot = np.sum(wd, axis=0)
    per_dof = np.where(tot > 0, np.sum(wd * np.sign(d), axis=0) / np.where(tot > 0, tot, 1), 1.0)
    re = np.linalg.norm(S.real, axis=(-2, -1))
    im = np.linalg.norm(S.imag, axis=(-2, -1))
    swapped = float(np.mean(im > re)) if t.size else 0.0
    problem = None
    if swapped > SWAP_FRACTION and vote < SWAP_PASSIVE:
        problem = (
            f"Imag H⁻¹ outweighs Real H⁻¹ on {swapped:.0%} of the lines (a lightly damped "
            f"structure has K − ω²M dominate): the data look one power of jω off the declared "
            f"kind (mobility read as receptance or accelerance, or the reverse)"
        )
    elif vote < -PASSIVE_VOTE:
        problem = (
            f"tr Imag H⁻¹ is negative on most reliable lines (weighted sign {vote:+.2f}; "
            f"+1 for a passive structure in exp(+jωt)): the data look conjugated "
            f"(exp(−jωt) convention, conjugated cross-spectrum) or two powers of jω off the "
            f"declared kind (accelerance read as receptance, or the reverse)"
        )
    return vote, swapped, per_dof, problem


def warn_convention(
    S: np.ndarray, sigma: np.ndarray | None, kind: str, *, stacklevel: int = 3
) -> str | None:
    """Run :func:`convention`; emit a :class:`~bayesdsm.ConventionWarning` if it fails.

    Returns the problem sentence (``None`` when the data pass).
    """
    *_, problem = convention(S, sigma)
    if problem is not None:
        warnings.warn(
            f"H declared as {kind}: {problem}. Check kind= and the sign convention "
            f"(H.conj()); otherwise the damping comes out negative or absurd.",
            ConventionWarning,
            stacklevel=stacklevel,
        )
    return problem
