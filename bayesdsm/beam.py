"""A free-free Euler-Bernoulli finite-element beam resembling the seed's aluminium beams.

Hermite cubic elements (transverse displacement ``w`` and rotation ``θ = dw/dx`` at each
node), consistent mass, free-free (the two rigid-body modes are kept). Global dof order
``[w_0, θ_0, w_1, θ_1, …]``: dof ``2p`` is the translation of node ``p``.

Dimensions. The seed gives none. The default is a 1 m × 50 mm × 13.6 mm aluminium bar
(E = 69 GPa, ρ = 2700 kg/m³), its thickness chosen so that the first flexible mode is at
the seed's 443.6 rad/s (Sec. 3.2.2.3, the damped beam): the model's first three flexible
modes are 444.1, 1224.2 and 2400 rad/s against the seed's 443.6, 1203.8 and 2329.3 (an
Euler-Bernoulli bar cannot match all three: the seed's ratios, 2.71 and 5.25, are below
the ideal free-free 2.76 and 5.40, as added sensor masses and damping layers make them).

Damping. ``damping="light"``: viscous modal damping ``zeta`` (default 0.5 %) on every
flexible mode (Hylok's bare beam). ``damping="cld"``: a constrained-layer treatment over
part of the length, modelled as structural damping ``D = η Σ_{e treated} K_e`` (loss
factor ``η`` of the treated elements' bending stiffness) on top of the light modal
damping; being local, it is non-proportional. The default (η = 0.02 over 0.1–0.7 L)
gives modal damping ratios 1.41, 1.23, 1.15 % (first three flexible modes; the
seed identified 1.3, 1.2, 1.3 %).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from . import _validate as v
from .systems import System
from .testsim.incompleteness import measured_subset

__all__ = ["FEBeam", "fe_beam", "BEAM_DAMPING"]

BEAM_DAMPING = ("light", "cld")


@dataclass(frozen=True, eq=False)
class FEBeam:
    """A finite-element beam and its measurement points.

    Attributes
    ----------
    system : System
        The full model: ``2 (n_elements + 1)`` dofs, translations and rotations.
    measured : ndarray of int, shape (points,)
        Indices into ``system``'s dofs of the measured translations (ascending ``x``).
    positions : ndarray, shape (points,)
        Their positions along the beam in m (``x = (p + ½) L / points``).
    nodes : ndarray, shape (n_elements + 1,)
        Node positions in m.
    params : dict
        Geometry (m), material (Pa, kg/m³) and damping settings used.
    """

    system: System
    measured: np.ndarray
    positions: np.ndarray
    nodes: np.ndarray
    params: dict = field(default_factory=dict)

    def frf(self, freqs: np.ndarray, kind: str = "receptance") -> np.ndarray:
        """Measured FRF matrix on ``freqs`` (Hz): shape (n_freq, points, points).

        Exactly the measured rows and columns of the full model's ``S(ω)⁻¹`` (see
        :func:`bayesdsm.testsim.measured_subset`), so the unmeasured rotations and the
        modes above the band are all in it: the incompleteness is real.
        """
        return measured_subset(self.system, self.measured, freqs, kind)


def element_matrices(length: float, EI: float, rhoA: float) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of one Hermite cubic beam element (dofs w1, θ1, w2, θ2)."""
    h = length
    Ke = (
        EI
        / h**3
        * np.array(
            [
                [12.0, 6 * h, -12.0, 6 * h],
                [6 * h, 4 * h**2, -6 * h, 2 * h**2],
                [-12.0, -6 * h, 12.0, -6 * h],
                [6 * h, 2 * h**2, -6 * h, 4 * h**2],
            ]
        )
    )
    Me = (
        rhoA
        * h
        / 420.0
        * np.array(
            [
                [156.0, 22 * h, 54.0, -13 * h],
                [22 * h, 4 * h**2, 13 * h, -3 * h**2],
                [54.0, 13 * h, 156.0, -22 * h],
                [-13 * h, -3 * h**2, -22 * h, 4 * h**2],
            ]
        )
    )
    return Ke, Me


def fe_beam(
    *,
    points: int = 6,
    n_elements: int = 48,
    damping: str = "light",
    zeta: float = 0.005,
    length: float = 1.0,
    width: float = 0.050,
    thickness: float = 0.0136,
    youngs_modulus: float = 69.0e9,
    density: float = 2700.0,
    cld_loss_factor: float = 0.02,
    cld_span: tuple[float, float] = (0.1, 0.7),
) -> FEBeam:
    """Free-free aluminium beam, Euler-Bernoulli FE model, measured at equally spaced points.

    Parameters
    ----------
    points : int
        Number of measurement points (the seed: 6 on Hylok's beam, 12 on the damped
        beam), at ``x = (p + ½) L / points`` on the centre line; their translations are
        measured, rotations are not.
    n_elements : int
        Number of elements; a multiple of ``2·points`` so that every point is a node.
    damping : {"light", "cld"}
        Light modal damping only, or with a constrained-layer (structural) treatment.
    zeta : float
        Modal damping ratio of every flexible mode (rigid-body modes get none), ``>= 0``.
    length, width, thickness : float
        Beam dimensions in m (bending about the width).
    youngs_modulus, density : float
        Material, Pa and kg/m³.
    cld_loss_factor : float
        Loss factor η of the treated elements' bending stiffness (``damping="cld"``).
    cld_span : (float, float)
        Treated part of the length as fractions ``(start, end)`` of ``L``; an element is
        treated when its midpoint lies inside.

    Returns
    -------
    FEBeam
    """
    p = v.positive_int(points, "points")
    ne = v.positive_int(n_elements, "n_elements")
    if ne % (2 * p):
        raise ValueError(
            f"n_elements must be a multiple of 2*points = {2 * p} so that every measurement "
            f"point is a node; received n_elements={ne}"
        )
    v.choice("damping", damping, BEAM_DAMPING)
    z = v.real(zeta, "zeta", minimum=0.0)
    Lb = v.real(length, "length", minimum=0.0, strict=True)
    b = v.real(width, "width", minimum=0.0, strict=True)
    t = v.real(thickness, "thickness", minimum=0.0, strict=True)
    E = v.real(youngs_modulus, "youngs_modulus", minimum=0.0, strict=True)
    rho = v.real(density, "density", minimum=0.0, strict=True)
    eta = v.real(cld_loss_factor, "cld_loss_factor", minimum=0.0)
    try:
        s0, s1 = (float(c) for c in cld_span)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"cld_span must be two floats (start, end); received {cld_span!r}") from exc
    if not 0.0 <= s0 < s1 <= 1.0:
        raise ValueError(f"cld_span must satisfy 0 <= start < end <= 1; received {cld_span!r}")

    A, I2 = b * t, b * t**3 / 12.0
    Ke, Me = element_matrices(Lb / ne, E * I2, rho * A)
    n = 2 * (ne + 1)
    K, M, Kt = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    mid = (np.arange(ne) + 0.5) / ne
    for e in range(ne):  # assembly: a loop over elements, not over frequency
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += Ke
        M[s, s] += Me
        if s0 <= mid[e] <= s1:
            Kt[s, s] += Ke
    K, M = 0.5 * (K + K.T), 0.5 * (M + M.T)
    nodes = np.linspace(0.0, Lb, ne + 1)
    C = _flexible_modal_damping(M, K, z, nodes)
    D = eta * 0.5 * (Kt + Kt.T) if damping == "cld" else None
    node_idx = (np.arange(p) * 2 + 1) * (ne // (2 * p))
    params = {
        "length_m": Lb,
        "width_m": b,
        "thickness_m": t,
        "youngs_modulus_Pa": E,
        "density_kg_m3": rho,
        "n_elements": ne,
        "points": p,
        "damping": damping,
        "zeta": z,
        "cld_loss_factor": eta if damping == "cld" else 0.0,
        "cld_span": (s0, s1) if damping == "cld" else None,
        "mass_kg": rho * A * Lb,
    }
    system = System(M, K, C, D, name=f"free-free FE beam ({damping}, {ne} elements)", info=params)
    return FEBeam(system, 2 * node_idx, nodes[node_idx], nodes, params)


def _flexible_modal_damping(M: np.ndarray, K: np.ndarray, zeta: float, nodes: np.ndarray) -> np.ndarray:
    """Modal damping ``zeta`` on the flexible modes; exactly none on the rigid-body ones.

    ``C = Pᵀ M Φ_f diag(2ζΩ) Φ_fᵀ M P`` with ``P = I − R (RᵀMR)⁻¹ RᵀM`` the M-orthogonal
    projector off the exact rigid-body vectors ``R`` (translation; rotation ``w = x``,
    ``θ = 1``), so that ``C R = 0`` to rounding. (A numerical eigen-solver returns the two
    zero eigenvalues as ±1e-10 of the first flexible one, with arbitrary vectors: their
    ``Ω = √|λ|`` would damp the rigid-body modes and break the beam's mirror symmetry.)
    """
    lam, phi = sla.eigh(K, M)
    flex = phi[:, 2:]
    C = M @ flex @ np.diag(2.0 * zeta * np.sqrt(lam[2:])) @ flex.T @ M
    x = np.repeat(nodes, 2)
    rot = np.arange(x.size) % 2 == 1
    R = np.stack([np.where(rot, 0.0, 1.0), np.where(rot, 1.0, x)], axis=1)
    P = np.eye(M.shape[0]) - R @ np.linalg.solve(R.T @ M @ R, R.T @ M)
    C = P.T @ C @ P
    return 0.5 * (C + C.T)
