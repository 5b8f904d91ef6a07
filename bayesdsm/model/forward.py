"""The forward FRF model of symmetric matrices and its analytic Jacobian.

``S(s) = Σ_blocks Σ_p φ_p(s, ω) X_p`` (see :mod:`bayesdsm.model.damping`), ``H = S⁻¹``,
evaluated at the Laplace variable ``s = σ + jω`` of each line: ``σ = 0`` for plain
FRFs, ``σ = 1/τ`` for records multiplied by a known exponential window ``e^{−t/τ}``
(which gives ``H_w(jω) = H(jω + 1/τ)``). The Jacobian of the model elements
``H_ab`` with respect to the upper-triangle element ``(i, j)`` of block matrix ``X_p`` is

    ∂H_ab = −φ_p(ω)(H_ai H_jb + H_aj H_ib)    (halved for i = j),

i.e. ``∂H = −H ∂S H``. :class:`Misfit` joins the model to data and a whitening and is
what the fit (:mod:`bayesdsm.model.fit`) minimises through its protocol: ``residuals(θ)``
(batched) and ``normal_equations(θ)`` (``JᵀJ``, ``Jᵀr`` from a per-line complex Jacobian
and a per-line whitening). Another forward model — a modal one (poles and residues of
measured rows and columns), or a criticism effect — offers the same two methods, with
its own Jacobian of the observed elements and the same whitening
(:mod:`bayesdsm.model.noise_model`).
"""

from __future__ import annotations

import numpy as np

from .._linalg import inv
from .damping import phi
from .layout import Layout

__all__ = ["FRFModel", "Misfit", "normal_equations", "real_jacobian", "unwindow"]


class FRFModel:
    """Receptance of K, M and damping blocks on given lines.

    Parameters
    ----------
    layout : Layout
        Blocks ``K``, ``M`` and the damping blocks (any order).
    w : ndarray, shape (n_freq,)
        Circular frequencies (rad/s).
    sigma : float
        Decay rate ``1/τ`` of a known exponential window (1/s); ``0`` for none.
    elements : {"upper", "all"}
        Elements of H the model returns: the upper triangle (``numpy.triu_indices``
        order; H of symmetric matrices is symmetric) or all ``n²``, row-major.
    synthesis : {"modal", "solve"}
        ``"modal"``: one eigen-decomposition per set (fast; needs ``M`` invertible and
        ``σ = 0``); ``"solve"``: a batched inverse of ``S`` on every line.
    """

    def __init__(
        self, layout: Layout, w: np.ndarray, sigma: float = 0.0, *, elements="upper", synthesis="modal"
    ) -> None:
        self.layout, self.w, self.sigma = layout, w, float(sigma)
        self.s = self.sigma + 1j * w
        n = layout.n
        if elements == "upper":
            self.a, self.b = np.triu_indices(n)
        else:
            self.a, self.b = (ix.ravel() for ix in np.indices((n, n)))
        self.modal = synthesis == "modal" and self.sigma == 0.0
        self.phi = np.stack(
            [f for name, count in layout.blocks for f in phi(name, count, self.s, w)], axis=1
        )  # (F, B)

    def stiffness(self, mats: dict[str, np.ndarray]) -> np.ndarray:
        """``S`` of a batch of parameter sets, shape (W, n_freq, n, n) complex."""
        S = 0.0
        k = 0
        for name, count in self.layout.blocks:
            X = mats[name].reshape(-1, count, self.layout.n, self.layout.n)
            for p in range(count):
                S = S + self.phi[None, :, k, None, None] * X[:, None, p]
                k += 1
        return S

    def receptance(self, mats: dict[str, np.ndarray], full: bool = False) -> np.ndarray:
        """Model H: the elements (W, n_freq, m), or with ``full`` (W, n_freq, n, n)."""
        n = self.layout.n
        upper = self.a.size < n * n
        if self.modal:
            from ..posterior.synthesis import receptance  # posterior imports this module

            H = receptance(
                self.w,
                mats["K"],
                mats["M"],
                C=mats.get("C"),
                D=mats.get("D"),
                L_coef=mats.get("L_coef"),
                tri=upper and not full,
            )
            if full or upper:
                return H
        else:
            H = inv(self.stiffness(mats))
            if full:
                return H
            if upper:
                return H[..., self.a, self.b]
        return H.reshape(*H.shape[:-2], n * n)

    def sensitivity(self, H: np.ndarray) -> np.ndarray:
        """``−(H_ai H_jb + H_aj H_ib)`` (halved for ``i = j``): shape (..., n_freq, m, T).

        ``H`` of shape (..., n_freq, n, n); rows: the model's elements ``(a, b)``,
        columns: the upper-triangle elements ``(i, j)`` of one block matrix. Multiply by
        a block's ``φ(ω)`` for its Jacobian columns.
        """
        a, b = self.a, self.b
        i, j = np.triu_indices(self.layout.n)
        G = -(
            H[..., a[:, None], i[None, :]] * H[..., j[None, :], b[:, None]]
            + H[..., a[:, None], j[None, :]] * H[..., i[None, :], b[:, None]]
        )
        G *= np.where(i == j, 0.5, 1.0)
        return G

    def jacobian(self, H: np.ndarray) -> np.ndarray:
        """Complex ``∂H_elements/∂θ`` of one set, shape (n_freq, m, n_par − [log s]).

        ``H``: that set's full receptance (n_freq, n, n).
        """
        G = self.sensitivity(H)
        F, m, T = G.shape
        return (G[:, :, None, :] * self.phi[:, None, :, None]).reshape(F, m, -1)


def real_jacobian(G: np.ndarray, phi_: np.ndarray) -> np.ndarray:
    """Real Jacobian ``(2·n_freq·m, B·T)`` of whitened ``G`` (n_freq, m, T) and ``φ`` (n_freq, B).

    Rows: line after line, the real parts of its ``m`` elements then their imaginary parts.
    """
    cols = []
    for c in range(phi_.shape[1]):
        Jb = G * phi_[:, c, None, None]
        cols.append(np.concatenate([Jb.real, Jb.imag], axis=1).reshape(-1, G.shape[-1]))
    return np.concatenate(cols, axis=1)


def normal_equations(G: np.ndarray, e: np.ndarray, phi_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``JᵀJ`` and ``Jᵀr`` of whitened ``G`` (n_freq, m, T), ``ẽ`` (n_freq, m), ``φ`` (n_freq, B).

    With complex ``J_k = G_k φ(ω_k)`` per line, ``JᵀJ = Re Σ_k J_kᴴ J_k`` and
    ``Jᵀr = Re Σ_k J_kᴴ ẽ_k``: one (T × T) product per line instead of a
    (2·n_freq·m × B·T) Jacobian. Any per-line whitening ``W_k`` commutes with the scalar
    ``φ(ω_k)``, so ``G`` and ``ẽ`` may be whitened by a general factor.
    """
    Gh = np.conj(np.swapaxes(G, -1, -2))
    Q = np.matmul(Gh, G)  # (F, T, T)
    q = np.matmul(Gh, e[:, :, None])[..., 0]  # (F, T)
    B, T = phi_.shape[1], G.shape[-1]
    pp = np.conj(phi_)[:, :, None] * phi_[:, None, :]  # (F, B, B)
    A = np.tensordot(pp, Q, axes=(0, 0)).real  # (B, B, T, T)
    A = np.transpose(A, (0, 2, 1, 3)).reshape(B * T, B * T)
    g = np.tensordot(np.conj(phi_), q, axes=(0, 0)).real.reshape(B * T)
    return A, g


class Misfit:
    """Whitened residual of a forward model against data, for the fit.

    Parameters
    ----------
    model : FRFModel
    data : ndarray, shape (n_freq, m), complex
        The observed elements (the model's ``elements``).
    whiten : Diagonal or PerLine
        Whitening of the elements (:mod:`bayesdsm.model.noise_model`).

    Notes
    -----
    ``½‖r‖²`` is the negative log-likelihood (noise level 1) up to a θ-independent
    constant. Parameters beyond the layout's blocks (``log s``) are ignored.
    """

    def __init__(self, model: FRFModel, data: np.ndarray, whiten) -> None:
        self.model, self.data, self.whiten = model, data, whiten

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Whitened real residuals (W, 2·n_freq·m), line after line (real, then imaginary)."""
        mats = self.model.layout.unpack(np.atleast_2d(theta))
        e = self.whiten((self.model.receptance(mats) - self.data[None])[..., None])[..., 0]
        return np.concatenate([e.real, e.imag], axis=-1).reshape(e.shape[0], -1)

    def _whitened(self, theta: np.ndarray):
        mats = self.model.layout.unpack(np.atleast_2d(theta)[:1])
        H = self.model.receptance(mats, full=True)[0]  # (F, n, n)
        G = self.whiten(self.model.sensitivity(H))
        e = self.whiten((H[:, self.model.a, self.model.b] - self.data)[..., None])[..., 0]
        return G, e

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """Analytic Jacobian of :meth:`residuals` for one set: (2·n_freq·m, n_par − [log s])."""
        G, _ = self._whitened(theta)
        return real_jacobian(G, self.model.phi)

    def normal_equations(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``JᵀJ`` and ``Jᵀr`` at one set, without forming ``J`` (see :func:`normal_equations`)."""
        G, e = self._whitened(theta)
        return normal_equations(G, e, self.model.phi)


def unwindow(M: np.ndarray, K: np.ndarray, C: np.ndarray, sigma: float):
    """The structure's ``M, K, C`` from those seen through an exponential window.

    ``H_w(jω) = H(jω + σ)`` is the FRF of ``(M, C + 2σM, K + σC + σ²M)``: mass-
    proportional viscous damping. Given the window's ``(M, C_w, K_w)``, returns
    ``(M, C_w − 2σM, K_w − σC − σ²M)`` (any leading axes).
    """
    C0 = C - 2 * sigma * M
    return M, K - sigma * C0 - sigma**2 * M, C0
