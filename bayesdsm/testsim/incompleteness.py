"""Incompleteness as an exact perturbation of an FRF matrix.

- :func:`measured_subset` and :func:`add_unmeasured_mode` (on a System), or
  :func:`unmeasured_mode` (on H): the measured sub-matrix of a larger model, a mode of a
  dof outside the measured set [``unmeasured_mode`` in :func:`bayesdsm.criticize`].

Convention: time dependence ``exp(+jωt)``, receptance ``H = S⁻¹`` with
``S(ω) = K − ω²M + jωC + jD``; freqs in Hz, ``ω = 2πf``. Functions on ``H`` accept
``(..., n_freq, n_out, n_in)`` and carry leading batch axes through (the
measurement effects are in :mod:`bayesdsm.testsim.effects`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import _validate as v
from ..systems import System
from .effects import _receptance_batch, _square

__all__ = ["measured_subset", "add_unmeasured_mode", "unmeasured_mode"]

#: Frequency lines solved per chunk in :func:`measured_subset` (bounds the memory of the
#: (chunk, n, n) dynamic stiffness to about 16·chunk·n² bytes).
_CHUNK_BYTES = 32 * 2**20


def measured_subset(
    system: System, dofs: Sequence[int], freqs: np.ndarray, kind: str = "receptance"
) -> np.ndarray:
    """The measured sub-matrix ``H[:, dofs, dofs]`` of the full model's FRF (incompleteness).

    Exactly the rows and columns ``dofs`` of ``S(ω)⁻¹`` of the whole system, computed by
    solving ``S X = E_dofs`` (no modal truncation): every mode of the larger model,
    including those of the unmeasured dofs, is in it, so its inverse is not the dynamic
    stiffness of any ``len(dofs)``-dof M, K, C model.

    Parameters
    ----------
    system : System
        The full model.
    dofs : sequence of int
        Measured dof indices, distinct, in ``[0, system.n)``; output and input order.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz.
    kind : {"receptance", "mobility", "accelerance"}
        Units of the returned FRF.

    Returns
    -------
    ndarray, shape (n_freq, len(dofs), len(dofs)), complex
    """
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    f = v.freqs(freqs)
    v.choice("kind", kind, v.KINDS)
    idx = system.subset(dofs)
    n = system.n
    E = np.zeros((n, idx.size))
    E[idx, np.arange(idx.size)] = 1.0
    chunk = max(1, _CHUNK_BYTES // (16 * n * n))
    parts = []
    for start in range(0, f.size, chunk):  # a handful of chunks bounds the memory
        S = system.S(f[start : start + chunk])
        try:
            X = np.linalg.solve(S, np.broadcast_to(E, (S.shape[0], n, idx.size)))
        except np.linalg.LinAlgError as exc:
            raise ValueError(
                "the system's dynamic stiffness is singular on a line in "
                f"[{f[start]:g}, {f[min(start + chunk, f.size) - 1]:g}] Hz"
            ) from exc
        parts.append(X[:, idx, :])
    return v.from_receptance(np.concatenate(parts, axis=0), f, kind)


def add_unmeasured_mode(
    system: System, dof: int, frequency_hz: float, mass: float, zeta: float = 0.01
) -> System:
    """Attach a hidden mass-spring-damper oscillator to ``dof``: one extra, unmeasured dof.

    The oscillator (mass ``m``, stiffness ``k = m (2π f_a)²``, dashpot ``2 ζ m 2π f_a``)
    hangs from ``dof``; the returned system has ``system.n + 1`` dofs, the new one last.
    Measuring only the original dofs (``measured_subset(new, range(system.n), freqs)``)
    shows an extra mode near ``frequency_hz`` (exactly at it as ``mass → 0``; the coupled
    pair splits for larger masses) that no ``system.n``-dof model of those dofs has.

    Parameters
    ----------
    system : System
        The measured structure (``L_extra`` is kept on the original dofs).
    dof : int
        Attachment dof in ``[0, system.n)``.
    frequency_hz : float
        The uncoupled oscillator's natural frequency in Hz, ``> 0``.
    mass : float
        Oscillator mass in kg, ``> 0``.
    zeta : float
        Its damping ratio (of the uncoupled oscillator), ``>= 0``.

    Returns
    -------
    System
    """
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    n = system.n
    i = v.index(dof, n, "dof")
    fa = v.real(frequency_hz, "frequency_hz", minimum=0.0, strict=True)
    m = v.real(mass, "mass", minimum=0.0, strict=True)
    z = v.real(zeta, "zeta", minimum=0.0)
    wa = 2.0 * np.pi * fa
    coupling = np.zeros((n + 1, n + 1))
    coupling[[i, n], [i, n]] = 1.0
    coupling[[i, n], [n, i]] = -1.0

    def grow(A: np.ndarray) -> np.ndarray:
        out = np.zeros((n + 1, n + 1))
        out[:n, :n] = A
        return out

    M = grow(system.M)
    M[n, n] = m
    extra = system.L_extra
    L_extra = None if extra is None else (lambda w: _grow_batch(extra(w), n))
    return System(
        M,
        grow(system.K) + m * wa**2 * coupling,
        grow(system.C) + 2 * z * m * wa * coupling,
        grow(system.D),
        L_extra=L_extra,
        name=f"{system.name} + hidden oscillator at dof {i}",
        info={**system.info, "unmeasured_mode": {"dof": i, "frequency_hz": fa, "mass": m, "zeta": z}},
    )


def _grow_batch(L: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros((L.shape[0], n + 1, n + 1))
    out[:, :n, :n] = L
    return out


def _oscillator_stiffness(w: np.ndarray, fa: float, m: float, zeta: float) -> np.ndarray:
    """Dynamic stiffness an oscillator (m, k, c) exerts at its base: −ω²m(k+jωc)/(k+jωc−ω²m)."""
    wa = 2.0 * np.pi * fa
    kc = m * wa**2 + 1j * w * (2.0 * zeta * m * wa)
    return -(w**2) * m * kc / (kc - w**2 * m)


def unmeasured_mode(
    H: np.ndarray,
    freqs: np.ndarray,
    frequency_hz: float,
    *,
    dof: int,
    mass: float,
    zeta: float = 0.01,
) -> np.ndarray:
    """The FRF of the structure with a hidden oscillator on ``dof``, computed from ``H``.

    The same physics as :func:`add_unmeasured_mode` (a mass ``m`` on a spring and dashpot
    tuned to ``frequency_hz`` with ratio ``ζ``, attached to ``dof`` and not measured), as a
    perturbation of a measured receptance: the condensed oscillator adds the dynamic
    stiffness ``z(ω) = −ω² m (k + jωc)/(k + jωc − ω² m)`` at ``dof`` and, by
    Sherman-Morrison, ``H_meas = H − z H[:, :, dof] H[:, dof, :] / (1 + z H[:, dof, dof])``.
    Reciprocal and passive; one extra mode near ``frequency_hz`` that no model on the
    measured dofs alone has.

    Parameters
    ----------
    H : ndarray, shape (..., n_freq, n, n), complex
        Receptance (m/N) of the measured structure; leading axes are batch axes.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz.
    frequency_hz : float
        Natural frequency of the uncoupled oscillator in Hz, ``> 0``.
    dof : int
        Attachment dof (row and column index) in ``[0, n)``.
    mass : float
        Oscillator mass in kg, ``> 0``.
    zeta : float
        Its damping ratio, ``>= 0``.

    Returns
    -------
    ndarray, shape like H, complex
    """
    Hm, f = _receptance_batch(H, freqs)
    _square(Hm, "an unmeasured mode")
    i = v.index(dof, Hm.shape[-1], "dof")
    fa = v.real(frequency_hz, "frequency_hz", minimum=0.0, strict=True)
    m = v.real(mass, "mass", minimum=0.0, strict=True)
    z = _oscillator_stiffness(v.omega(f), fa, m, v.real(zeta, "zeta", minimum=0.0))
    col, row = Hm[..., :, :, i], Hm[..., :, i, :]  # (..., n_freq, n)
    denom = 1.0 + z * Hm[..., :, i, i]
    return Hm - (z / denom)[..., None, None] * col[..., :, None] * row[..., None, :]
