"""Measurement effects as pure perturbations of an FRF matrix (or of a System).

Each function takes the exact quantity and returns what a test with that one effect
would measure, in closed form, vectorised over frequency. Functions acting on ``H``
accept ``H`` of shape ``(..., n_freq, n_out, n_in)``: any leading batch axes (Monte Carlo
realisations) are carried through, so that each can serve as the ``perturb`` callable of
:func:`bayesdsm.noise.monte_carlo`, e.g. ``perturb=lambda H, rng: channel_gain(H, 2, 1.05)``.
None of the effects here is random; variance noise lives in :mod:`bayesdsm.noise` and the
truncation (leakage) of a finite record in the test simulation.

Convention: time dependence ``exp(+jωt)``, receptance ``H = S⁻¹`` with
``S(ω) = K − ω²M + jωC + jD``; freqs in Hz, ``ω = 2πf``. ``H`` must be a receptance
(m/N) where an attachment's dynamic stiffness is added (mass loading): convert mobility
or accelerance first.

Effects (names of :func:`bayesdsm.criticize`'s table in brackets):

- :func:`exponential_window` - a window ``exp(−t/τ)`` on an impulse test [none: it is
  indistinguishable from added damping];
- :func:`mass_loading` - the exciter's attachment at the excited dof [``mass_loading``];
- :func:`roving_sensor_mass` - a roving accelerometer's mass at the response dof;
- :func:`channel_gain` - one channel scaled, −1 for reversed polarity [``channel_gain``];
- :func:`channel_delay` - one channel delayed [``channel_delay``];
- :func:`add_dynamic_stiffness` - any change ``ΔS(ω)`` of the structure, on H (e.g.
  ``jD`` for ``structural_damping``, ``j ΔL(ω)`` for ``frequency_dependent_damping``);
- incompleteness lives in :mod:`bayesdsm.testsim.incompleteness` (``measured_subset``,
  ``add_unmeasured_mode``, ``unmeasured_mode``).

Composition: the channel effects commute with each other and with every other effect.
The attachment effects (mass loading, roving sensor) are exact one at a time; applying a
roving shaker's and a roving sensor's loading one after the other is a first-order
approximation of a test with both (the exact measured element is
``[(S + z_j e_j e_jᵀ + w_i e_i e_iᵀ)⁻¹]_ij``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import _validate as v
from ..systems import System

__all__ = [
    "exponential_window",
    "remove_exponential_window",
    "mass_loading",
    "roving_sensor_mass",
    "channel_gain",
    "channel_delay",
    "add_dynamic_stiffness",
]

MASS_LOADING_TESTS = ("roving", "mimo")


def exponential_window(system: System, tau: float) -> System:
    """The system whose FRF an impulse test with an exponential window ``exp(−t/τ)`` measures.

    Multiplying every impulse response ``h(t) = Σ_r R_r e^{λ_r t}`` by ``e^{−t/τ}`` moves
    every pole by ``−1/τ``: ``H_w(ω) = H(ω − j/τ)`` in the ``exp(+jωt)`` convention. For
    ``S(ω) = K − ω²M + jωC + jD`` the substitution ``ω → ω − j/τ`` is exact and gives
    again a viscous system::

        K_w = K + C/τ + M/τ²,    C_w = C + 2M/τ,    D_w = D,    M_w = M.

    The window therefore adds the mass-proportional damping ``2M/τ`` (and a small
    stiffness ``C/τ + M/τ²``): mode r's damping ratio grows by about ``1/(τ Ω_r)``. From
    ``H`` alone this is indistinguishable from genuine proportional-like damping; only the
    known window setting (``τ``) removes it, by this same formula with ``−τ``.

    The force window is taken as 1 over the (instantaneous) impulse; the record is taken
    as long enough that the windowed response has decayed (no truncation: leakage is a
    separate effect).

    Parameters
    ----------
    system : System
        The structure tested. Its ``D`` enters as a complex stiffness ``K + jD`` in the
        Laplace variable (the usual hysteretic model), so its poles shift like the others.
    tau : float
        Window time constant τ in seconds, ``> 0`` (window ``w(t) = exp(−t/τ)``, ``t ≥ 0``
        from the impact).

    Returns
    -------
    System
        A new system whose ``frf(freqs)`` is the windowed FRF.

    Raises
    ------
    ValueError
        If ``tau`` is not finite and > 0, or ``system`` has an ``L_extra`` (a general
        frequency-dependent loss has no closed-form continuation to complex ω).
    """
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    t = v.real(tau, "tau", minimum=0.0, strict=True)
    if system.L_extra is not None:
        raise ValueError(
            "system has an L_extra (frequency-dependent loss): the exponential window's "
            "closed form H(ω − j/τ) needs L(ω) = ωC + D; received a system with L_extra"
        )
    M, C = system.M, system.C
    return System(
        M,
        system.K + C / t + M / t**2,
        C + 2.0 * M / t,
        system.D,
        name=f"{system.name} (exponential window tau={t:g} s)",
        info={**system.info, "window_tau_s": t},
    )


def remove_exponential_window(system: System, tau: float) -> System:
    """Undo a known exponential window: the system before :func:`exponential_window`.

    ``K = K_w − C_w/τ + M/τ²``, ``C = C_w − 2M/τ`` (the substitution ``ω → ω + j/τ``).
    Applied to a model identified from windowed data (e.g. ``System(M, K, C)`` from
    :func:`bayesdsm.dsm`), it removes the window's added damping, which cannot be told
    apart from the structure's own damping in the data.

    Parameters
    ----------
    system : System
        A model of the windowed measurement (no ``L_extra``).
    tau : float
        The window's time constant in s, ``> 0``.

    Returns
    -------
    System
    """
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    t = v.real(tau, "tau", minimum=0.0, strict=True)
    if system.L_extra is not None:
        raise ValueError("system has an L_extra: the window's closed form needs L(ω) = ωC + D")
    M, C = system.M, system.C
    return System(
        M,
        system.K - C / t + M / t**2,
        C - 2.0 * M / t,
        system.D,
        name=f"{system.name} (window tau={t:g} s removed)",
        info=dict(system.info),
    )


def _receptance_batch(H: object, freqs: object) -> tuple[np.ndarray, np.ndarray]:
    Hm = v.frf_batch(H, square=False)
    return Hm, v.freqs(freqs, Hm.shape[-3])


def _square(H: np.ndarray, what: str) -> None:
    if H.shape[-1] != H.shape[-2]:
        raise ValueError(
            f"H must be square (the same dofs as outputs and inputs, dof j = column j) for "
            f"{what}; received shape {H.shape}"
        )


def _attachment(w: np.ndarray, mass: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
    """Dynamic stiffness ``z = k − ω²m`` of attachments, shape (n_freq, n_dof) (N/m)."""
    return stiffness[None, :] - (w**2)[:, None] * mass[None, :]


def mass_loading(
    H: np.ndarray,
    freqs: np.ndarray,
    added_mass: float | Sequence[float],
    added_stiffness: float | Sequence[float] = 0.0,
    *,
    test: str = "roving",
) -> np.ndarray:
    """FRF measured with the exciter's attachment moving with the excited dof.

    The attachment (force gauge, stinger tip, the part of the exciter on the structure's
    side of the force measurement) adds the dynamic stiffness ``z_j = k_a − ω² m_a`` at
    excited dof ``j``: the tested structure is ``S + z_j e_j e_jᵀ`` rather than ``S``.

    - ``test="roving"``: a SIMO test per column with one shaker moved from dof to dof
      (column ``j`` measured with the shaker at dof ``j`` only). By Sherman-Morrison,
      ``H_meas[:, :, j] = H[:, :, j] / (1 + z_j H[:, j, j])``. Each column sees another
      structure, so reciprocity is broken: ``H_meas[i, j] ≠ H_meas[j, i]``.
    - ``test="mimo"``: all shakers attached at once (MIMO test):
      ``H_meas = (S + diag(z))⁻¹ = H (I + diag(z) H)⁻¹``. One (heavier) structure,
      reciprocal, passive; its natural frequencies are lowered.

    Parameters
    ----------
    H : ndarray, shape (..., n_freq, n, n), complex
        Exact receptance (m/N) of the structure; column ``j`` excited at dof ``j`` (the
        dof of row ``j``). Leading axes are batch axes.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz.
    added_mass : float or sequence of n floats
        Moving mass ``m_a`` at each excited dof in kg, ``>= 0`` (a scalar: the same at all).
    added_stiffness : float or sequence of n floats
        Stiffness ``k_a`` at each excited dof in N/m, ``>= 0`` (e.g. a stinger's axial
        stiffness to a grounded shaker body). Default 0.
    test : {"roving", "mimo"}
        Test type, as above.

    Returns
    -------
    ndarray, shape like H, complex
        The measured receptance.
    """
    Hm, f = _receptance_batch(H, freqs)
    _square(Hm, "mass loading")
    test = v.choice("test", test, MASS_LOADING_TESTS)
    n = Hm.shape[-1]
    z = _attachment(
        v.omega(f),
        v.per_dof(added_mass, n, "added_mass"),
        v.per_dof(added_stiffness, n, "added_stiffness"),
    )
    if test == "roving":
        diag = np.diagonal(Hm, axis1=-2, axis2=-1)  # (..., n_freq, n): H_jj
        return Hm / (1.0 + z * diag)[..., None, :]
    return add_dynamic_stiffness(Hm, z[:, :, None] * np.eye(n))


def roving_sensor_mass(H: np.ndarray, freqs: np.ndarray, mass: float | Sequence[float]) -> np.ndarray:
    """FRF measured with one roving accelerometer of mass ``m_s`` at the response dof.

    Row ``i`` is measured with the sensor at dof ``i`` (and nowhere else), so it comes
    from ``S + (−ω² m_s) e_i e_iᵀ``: ``H_meas[:, i, :] = H[:, i, :] / (1 − ω² m_i H[:, i, i])``.
    Each row sees another structure: reciprocity is broken. (Sensors that stay on the
    structure throughout are one modified structure: use
    ``mass_loading(H, freqs, m, test="mimo")``.)

    Parameters
    ----------
    H : ndarray, shape (..., n_freq, n, n), complex
        Exact receptance (m/N), rows and columns the same dofs.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz.
    mass : float or sequence of n floats
        Sensor (and mount) mass in kg at each response dof, ``>= 0``.

    Returns
    -------
    ndarray, shape like H, complex
    """
    Hm, f = _receptance_batch(H, freqs)
    _square(Hm, "a roving sensor")
    n = Hm.shape[-1]
    z = _attachment(v.omega(f), v.per_dof(mass, n, "mass"), np.zeros(n))
    diag = np.diagonal(Hm, axis1=-2, axis2=-1)
    return Hm / (1.0 + z * diag)[..., :, None]


def channel_gain(H: np.ndarray, channel: int, gain: float) -> np.ndarray:
    """Response channel ``channel`` scaled by ``gain`` (measured/true; −1: reversed polarity).

    ``H_meas[..., :, channel, :] = gain · H[..., :, channel, :]``; exactly inverted by
    ``channel_gain(H_meas, channel, 1/gain)``. Breaks reciprocity unless ``gain == 1``.

    Parameters
    ----------
    H : ndarray, shape (..., n_freq, n_out, n_in), complex
        FRF of any kind (receptance, mobility, accelerance).
    channel : int
        Row (response channel) index in ``[0, n_out)``.
    gain : float
        Real, non-zero calibration factor, measured/true.

    Returns
    -------
    ndarray, shape like H, complex
    """
    Hm = v.frf_batch(H, square=False)
    i = v.index(channel, Hm.shape[-2], "channel")
    g = v.real(gain, "gain")
    if g == 0.0:
        raise ValueError("gain must be non-zero (a dead channel is not a gain error); received 0")
    scale = np.ones(Hm.shape[-2])
    scale[i] = g
    return Hm * scale[:, None]


def channel_delay(H: np.ndarray, freqs: np.ndarray, channel: int, delay_s: float) -> np.ndarray:
    """Response channel ``channel`` delayed by ``delay_s`` seconds.

    A delay ``τ`` of a signal multiplies its spectrum by ``exp(−jωτ)`` (``exp(+jωt)``
    convention): ``H_meas[..., k, channel, :] = exp(−j ω_k τ) · H[..., k, channel, :]``.
    Exactly inverted by ``channel_delay(H_meas, freqs, channel, -delay_s)``; breaks
    reciprocity for ``τ ≠ 0``.

    Parameters
    ----------
    H : ndarray, shape (..., n_freq, n_out, n_in), complex
        FRF of any kind; leading axes are batch axes.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz.
    channel : int
        Row (response channel) index in ``[0, n_out)``.
    delay_s : float
        Delay in seconds (positive: the channel lags; negative values advance it).

    Returns
    -------
    ndarray, shape like H, complex
    """
    Hm, f = _receptance_batch(H, freqs)
    i = v.index(channel, Hm.shape[-2], "channel")
    tau = v.real(delay_s, "delay_s")
    phase = np.ones((f.size, Hm.shape[-2]), dtype=complex)
    phase[:, i] = np.exp(-1j * v.omega(f) * tau)
    return Hm * phase[:, :, None]


def add_dynamic_stiffness(H: np.ndarray, delta_S: np.ndarray) -> np.ndarray:
    """The receptance of the structure changed by ``ΔS``: ``(H⁻¹ + ΔS)⁻¹ = H (I + ΔS H)⁻¹``.

    Exact and computed without inverting ``H`` (which may be ill-conditioned). For
    example ``ΔS = 1j * D`` adds structural damping ``D``; ``ΔS = 1j * ΔL(ω)`` a
    frequency-dependent loss; ``ΔS = K_a − ω² M_a`` an attachment.

    Parameters
    ----------
    H : ndarray, shape (..., n_freq, n, n), complex
        Receptance (m/N); leading axes are batch axes.
    delta_S : ndarray, shape (n, n) or broadcastable to H
        The change of dynamic stiffness (N/m), real or complex.

    Returns
    -------
    ndarray, shape like H, complex
    """
    Hm = v.frf_batch(H)
    try:
        dS = np.asarray(delta_S)
    except Exception as exc:  # noqa: BLE001 - report any conversion failure uniformly
        raise TypeError(f"delta_S must be a numeric array; received {type(delta_S).__name__}") from exc
    if not np.issubdtype(dS.dtype, np.number) or dS.ndim < 2:
        raise ValueError(f"delta_S must be a numeric (..., n, n) array; received shape {dS.shape}")
    if not np.all(np.isfinite(dS)):
        raise ValueError("delta_S must be finite")
    try:
        shape = np.broadcast_shapes(dS.shape, Hm.shape)
    except ValueError as exc:
        raise ValueError(
            f"delta_S must broadcast to H's shape {Hm.shape}; received shape {dS.shape}"
        ) from exc
    if shape != Hm.shape:
        raise ValueError(f"delta_S must broadcast to H's shape {Hm.shape}; received shape {dS.shape}")
    A = np.eye(Hm.shape[-1]) + dS @ Hm
    return np.swapaxes(np.linalg.solve(np.swapaxes(A, -1, -2), np.swapaxes(Hm, -1, -2)), -1, -2)
