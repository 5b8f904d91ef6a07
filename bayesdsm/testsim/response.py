"""Exact time-domain responses of a ``bayesdsm.System`` to sampled forces.

Two exact simulators:

- :func:`simulate`: the transient response from rest of a viscously damped System to a
  force that is linear between samples (``hold="foh"``) or constant over each sample
  (``hold="zoh"``). Each pole of the pole–residue form (``bayesdsm.testsim._modal``) is
  advanced by its exact one-step recursion, ``q[n] = e^{λh} q[n−1] + b₀ u[n−1] + b₁ u[n]``,
  and undamped rigid-body modes by exact double integration; no ODE step error.
  :func:`discrete_frf` is the exact FRF between the sampled force and the sampled
  response of that simulation (it tends to ``System.frf`` as ``fs`` grows).
- :func:`periodic_response`: the periodic steady state of any System (also structural
  or frequency-dependent damping) to a periodic force, ``Y_k = H(f_k) U_k`` on the DFT
  lines: exact for a force that is the trigonometric interpolant of its samples (a
  multisine, e.g. :func:`bayesdsm.testsim.pseudo_random`).

Outputs are displacement (m), velocity (m/s) or acceleration (m/s²); forces in N.
Arrays are laid out ``(..., n_samples, n_channels)``; leading axes (blocks) are batched.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.signal as ss

from .. import _validate as v
from ..systems import System
from . import _modal

__all__ = ["simulate", "periodic_response", "discrete_frf", "blocks", "OUTPUTS"]

OUTPUTS = tuple(_modal.KIND_OF_OUTPUT)
HOLDS = ("foh", "zoh")
_KIND = {0: "receptance", 1: "mobility", 2: "accelerance"}


def _phi(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``φ₁(z) = (eᶻ − 1)/z`` and ``φ₂(z) = (eᶻ − 1 − z)/z²``, accurate for small ``|z|``."""
    z = np.asarray(z, dtype=complex)
    small = np.abs(z) < 0.1
    zs = np.where(small, 1.0, z)
    e1 = np.expm1(zs)
    p1, p2 = e1 / zs, (e1 - zs) / zs**2
    # Taylor series: φ₁ = Σ z^k/(k+1)!, φ₂ = Σ z^k/(k+2)!, k = 0..9 (error < 1e-17 at 0.1).
    s1 = np.zeros_like(z)
    s2 = np.zeros_like(z)
    fact1, fact2 = 1.0, 2.0
    for k in range(10):
        s1 = s1 + z**k / fact1
        s2 = s2 + z**k / fact2
        fact1 *= k + 2
        fact2 *= k + 3
    return np.where(small, s1, p1), np.where(small, s2, p2)


def _coefficients(poles: np.ndarray, h: float, hold: str) -> tuple[np.ndarray, ...]:
    """``E = e^{λh}``, ``b₀``, ``b₁`` of the exact one-step recursion of each pole."""
    z = poles * h
    p1, p2 = _phi(z)
    if hold == "foh":
        return np.exp(z), h * (p1 - p2), h * p2
    return np.exp(z), h * p1, np.zeros_like(z)


def _dofs(system: System, dofs: Sequence[int] | None, name: str, n_cols: int | None) -> np.ndarray:
    if dofs is None:
        if n_cols is not None and n_cols != system.n:
            raise ValueError(
                f"{name} must be given when the force has {n_cols} column(s) and the system "
                f"{system.n} dofs"
            )
        return np.arange(system.n)
    try:
        idx = system.subset(dofs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: {exc}") from exc
    if n_cols is not None and idx.size != n_cols:
        raise ValueError(f"{name} has {idx.size} dofs but forces have {n_cols} column(s)")
    return idx


def _check(system: object, forces: object, fs: object, output: str) -> tuple[np.ndarray, float, int]:
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    u = np.asarray(forces)
    if u.ndim < 2:
        raise ValueError(f"forces must have shape (..., n_samples, n_in); received shape {u.shape}")
    u = v.numeric_array(u, "forces", ndim=u.ndim, real=True)
    fs = v.real(fs, "fs", minimum=0.0, strict=True)
    p = _modal.KIND_OF_OUTPUT[v.choice("output", output, OUTPUTS)]
    return u, fs, p


def simulate(
    system: System,
    forces: np.ndarray,
    fs: float,
    *,
    inputs: Sequence[int] | None = None,
    outputs: Sequence[int] | None = None,
    output: str = "displacement",
    hold: str = "foh",
) -> np.ndarray:
    """Exact transient response from rest of a viscous System to sampled forces.

    Parameters
    ----------
    system : System
        Viscously damped (``D = 0``, no ``L_extra``); rigid-body modes must be undamped.
    forces : ndarray, shape (..., n_samples, n_in)
        Force samples in N at ``t = n/fs``; the structure is at rest at ``t = 0`` and the
        force is zero before (so ``forces[..., 0, :] != 0`` is a jump at ``t = 0``; the
        response is then the sampled response of :func:`discrete_frf` only if the first
        sample is 0, as for a hammer pulse or a burst).
    fs : float
        Sampling rate in Hz.
    inputs, outputs : sequence of int, optional
        Dofs the force columns act on and the dofs returned (default: all).
    output : {"displacement", "velocity", "acceleration"}
        Quantity returned.
    hold : {"foh", "zoh"}
        Interpolation of the force between samples: linear (first-order hold) or
        constant (zero-order hold). The response is exact for that force.

    Returns
    -------
    ndarray, shape (..., n_samples, n_out)
        Response samples in m, m/s or m/s².
    """
    u, fs, p = _check(system, forces, fs, output)
    v.choice("hold", hold, HOLDS)
    i_in = _dofs(system, inputs, "inputs", u.shape[-1])
    i_out = _dofs(system, outputs, "outputs", None)
    mod = _modal.modal(system)
    h = 1.0 / fs
    E, b0, b1 = _coefficients(mod.poles, h, hold)
    u_prev = np.concatenate([np.zeros_like(u[..., :1, :]), u[..., :-1, :]], axis=-2)
    first = np.zeros(u.shape[-2], bool)
    first[0] = True
    y = _apply(u, mod.direct(p)[np.ix_(i_out, i_in)])
    # Residues of distinct poles are rank one, R_r = l_r r_rᵀ: filter the scalar modal
    # force r_rᵀu of each pole. A pole with Im < 0 is the conjugate of one with Im > 0
    # (real forces), added through 2·Re.
    lam = mod.poles
    keep = lam.imag >= -1e-12 * np.abs(lam)
    weight = np.where(np.abs(lam.imag) <= 1e-12 * np.abs(lam), 1.0, 2.0)[keep]
    z = _apply(u, mod.right[keep][:, i_in])  # (..., n_samples, n_kept) complex
    z_prev = np.concatenate([np.zeros_like(z[..., :1, :]), z[..., :-1, :]], axis=-2)
    drive = b0[keep] * z_prev + b1[keep] * z
    drive[..., 0, :] = 0.0
    q = np.empty_like(drive)
    for j, e in enumerate(E[keep]):
        q[..., j] = ss.lfilter([1.0], [1.0, -e], drive[..., j], axis=-1)
    y += _apply(q * weight, (mod.left[keep][:, i_out] * (lam[keep] ** p)[:, None]).T).real
    if mod.n_rigid and p < 2:
        y += _apply(_rigid(u, u_prev, first, h, hold, p), mod.rigid[np.ix_(i_out, i_in)])
    return y


def _apply(x: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``x @ G.T`` over the last axis: (..., n_samples, n_in) × (n_out, n_in).

    ``einsum`` rather than ``matmul``: for these tall, skinny products it was ~4× faster
    than the BLAS call on the shared 2-core machine.
    """
    return np.einsum("...ti,oi->...to", x, G)


def _rigid(
    u: np.ndarray, u_prev: np.ndarray, first: np.ndarray, h: float, hold: str, p: int
) -> np.ndarray:
    """Exact velocity (p=1) or displacement (p=0) of a unit free mass under the held force."""
    if hold == "foh":
        dv = np.where(first[:, None], 0.0, 0.5 * h * (u_prev + u))
    else:
        dv = np.where(first[:, None], 0.0, h * u_prev)
    vel = np.cumsum(dv, axis=-2)
    if p == 1:
        return vel
    v_prev = np.concatenate([np.zeros_like(vel[..., :1, :]), vel[..., :-1, :]], axis=-2)
    if hold == "foh":
        dx = h * v_prev + h**2 * (u_prev / 3 + u / 6)
    else:
        dx = h * v_prev + 0.5 * h**2 * u_prev
    return np.cumsum(np.where(first[:, None], 0.0, dx), axis=-2)


def discrete_frf(
    system: System, freqs: np.ndarray, fs: float, *, output: str = "displacement", hold: str = "foh"
) -> np.ndarray:
    """Exact FRF between the sampled force and response of :func:`simulate`.

    With ``z = e^{jωh}``, ``h = 1/fs``, each pole contributes
    ``R λ^p (b₁ + b₀ z⁻¹)/(1 − e^{λh} z⁻¹)``; the rigid-body and direct terms are the
    z-transforms of their exact recursions. It converges to ``(jω)^p H(jω)`` as
    ``fs → ∞`` (relative error of order ``(ωh)²``).

    Returns
    -------
    ndarray, shape (n_freq, n, n), complex
        In m/N, (m/s)/N or (m/s²)/N.
    """
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    f = v.freqs(freqs)
    fs = v.real(fs, "fs", minimum=0.0, strict=True)
    p = _modal.KIND_OF_OUTPUT[v.choice("output", output, OUTPUTS)]
    v.choice("hold", hold, HOLDS)
    mod = _modal.modal(system)
    h = 1.0 / fs
    zi = np.exp(-2j * np.pi * f * h)  # z⁻¹
    E, b0, b1 = _coefficients(mod.poles, h, hold)
    Q = (b1[None, :] + b0[None, :] * zi[:, None]) / (1.0 - E[None, :] * zi[:, None])
    out = np.einsum("kr,rij->kij", Q * mod.poles[None, :] ** p, mod.residues)
    out = out + mod.direct(p)[None]
    if mod.n_rigid and p < 2:
        dv = (0.5 * h * (1 + zi) if hold == "foh" else h * zi) / (1 - zi)
        if p == 1:
            g = dv
        else:
            dx = h**2 * (zi / 3 + 1 / 6) if hold == "foh" else 0.5 * h**2 * zi
            g = (h * zi * dv + dx) / (1 - zi)
        out = out + g[:, None, None] * mod.rigid[None]
    return out


def _zero_hz(system: System, p: int) -> np.ndarray:
    """``(jω)^p H`` at 0 Hz: its limit, or ``ValueError`` where it is infinite."""
    rb = _modal.rigid_modes(system)
    if rb.shape[1]:
        if p < 2:
            raise ValueError(
                f"forces have a 0 Hz component and the system rigid-body modes: its steady-"
                f"state {'displacement' if p == 0 else 'velocity'} is unbounded; remove the "
                "mean of the force or use output='acceleration'"
            )
        return rb @ rb.T
    if p > 0:
        return np.zeros((system.n, system.n))
    return np.linalg.inv(system.S(np.zeros(1))[0])


def periodic_response(
    system: System,
    forces: np.ndarray,
    fs: float,
    *,
    inputs: Sequence[int] | None = None,
    outputs: Sequence[int] | None = None,
    output: str = "displacement",
) -> np.ndarray:
    """Periodic steady-state response to one period of a periodic force.

    ``Y_k = (jω_k)^p H(ω_k) U_k`` on every DFT line of the period ``T = n_samples/fs``,
    with ``U = rfft(forces)``; at 0 Hz the limit of ``(jω)^p H`` is used (the rigid-body
    projector for acceleration). Any System is allowed, structural damping included.

    Parameters
    ----------
    system : System
        Any System.
    forces : ndarray, shape (..., n_samples, n_in)
        One period of the force in N.
    fs : float
        Sampling rate in Hz.
    inputs, outputs : sequence of int, optional
        Dofs the force columns act on and the dofs returned (default: all).
    output : {"displacement", "velocity", "acceleration"}
        Quantity returned.

    Returns
    -------
    ndarray, shape (..., n_samples, n_out)
        One period of the steady-state response.
    """
    u, fs, p = _check(system, forces, fs, output)
    i_in = _dofs(system, inputs, "inputs", u.shape[-1])
    i_out = _dofs(system, outputs, "outputs", None)
    n = u.shape[-2]
    U = np.fft.rfft(u, axis=-2)
    f = np.fft.rfftfreq(n, 1.0 / fs)
    H = np.zeros((f.size, i_out.size, i_in.size), complex)
    if f.size > 1:
        H[1:] = system.frf(f[1:], _KIND[p])[np.ix_(np.arange(f.size - 1), i_out, i_in)]
    if np.any(np.abs(U[..., 0, :]) > 1e-12 * max(np.abs(U).max(), 1e-300)):
        H[0] = _zero_hz(system, p)[np.ix_(i_out, i_in)]
    Y = np.einsum("koi,...ki->...ko", H, U)
    return np.fft.irfft(Y, n, axis=-2)


def blocks(signal: np.ndarray, n_samples: int, *, discard: int = 0) -> np.ndarray:
    """Cut records ``(..., n_total, n_ch)`` into consecutive blocks of ``n_samples``.

    The first ``discard`` samples (a start-up transient) are dropped, then as many whole
    blocks as fit; the leading axes are flattened into the block axis.

    Returns
    -------
    ndarray, shape (n_blocks, n_samples, n_ch)
    """
    x = np.asarray(signal)
    if x.ndim < 2:
        raise ValueError(f"signal must have shape (..., n_total, n_ch); received {x.shape}")
    x = v.numeric_array(x, "signal", ndim=x.ndim, real=True)
    n = v.positive_int(n_samples, "n_samples")
    d = v.positive_int(discard, "discard", minimum=0)
    nb = (x.shape[-2] - d) // n
    if nb < 1:
        raise ValueError(f"signal of {x.shape[-2]} samples holds no block of {n} after discarding {d}")
    x = x[..., d : d + nb * n, :]
    x = x.reshape(*x.shape[:-2], nb, n, x.shape[-1])
    return x.reshape(-1, n, x.shape[-1])
