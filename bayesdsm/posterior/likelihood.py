"""Log-likelihoods and log-priors, vectorised over parameter sets (walkers) and lines.

``FRFLikelihood``: complex Gaussian on the measured receptance,
``H_obs = H(θ) + e``, ``E|e|² = σ²`` per element and line (real and imaginary parts
each ``σ²/2``). ``DSMLikelihood``: Gaussian on the upper triangle of the symmetrised
``L_obs = Imag H_obs⁻¹`` with the first-order variance of ``δS = −S δH S``. Where the
noise is unknown, ``σ = s·σ₀`` with ``log s`` a parameter (flat prior on ``log s``).
"""

from __future__ import annotations

import numpy as np

from ..types import basis
from .params import Layout
from .synthesis import receptance

__all__ = ["FRFLikelihood", "DSMLikelihood", "dsm_data"]

_LOG_PI = np.log(np.pi)
_LOG_2PI = np.log(2.0 * np.pi)
_CHUNK = 64  # parameter sets per synthesis call


class FRFLikelihood:
    """Complex Gaussian likelihood of the receptance, with physical priors.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Measured receptance.
    w : ndarray, shape (n_freq,)
        Circular frequencies (rad/s).
    sigma0 : ndarray, shape (n_freq, n, n)
        Standard deviation of each element (absolute); multiplied by ``s`` when the
        layout samples ``log s``.
    layout : Layout
        Blocks ``K``, ``M`` and the damping blocks.
    psd_lines : ndarray, shape (n_check,)
        Circular frequencies on which ``L(ω)`` must be positive semidefinite (the
        band's ends for the linear models; a grid for ``poly``).

    Notes
    -----
    Priors: flat on every free element, restricted to ``M`` positive definite and
    ``L(ω)`` positive semidefinite on ``psd_lines`` (hard constraints); flat on
    ``log s``.
    """

    def __init__(self, H, w, sigma0, layout: Layout, psd_lines):
        n = H.shape[-1]
        iu = np.triu_indices(n)
        prec = 1.0 / sigma0**2  # (F, n, n)
        # H(θ) is symmetric: the pair (H_ij, H_ji) of observations is one observation of
        # the upper element with precision p_ij + p_ji at the precision-weighted mean,
        # plus a θ-independent misfit p_ij p_ji/(p_ij + p_ji)·|H_ij − H_ji|².
        pt = prec + np.swapaxes(prec, -1, -2)
        pt[:, np.arange(n), np.arange(n)] *= 0.5
        c = (prec * H + np.swapaxes(prec * H, -1, -2)) / (prec + np.swapaxes(prec, -1, -2))
        pair = prec * np.swapaxes(prec, -1, -2) / (prec + np.swapaxes(prec, -1, -2))
        gap = np.abs(H - np.swapaxes(H, -1, -2)) ** 2
        self.c = c[:, iu[0], iu[1]]  # (F, T)
        self.prec = pt[:, iu[0], iu[1]]  # (F, T)
        self.misfit0 = 0.5 * np.sum(pair * gap, axis=(-2, -1))  # (F,) each pair counted once
        self.log_norm = -np.sum(_LOG_PI + np.log(sigma0**2), axis=(-2, -1))  # (F,)
        self.H = H
        self.n_el = n * n
        self.w = w
        self.layout = layout
        self.psd_lines = np.asarray(psd_lines, dtype=float)
        self.n_obs = H.size

    def _damping_L(self, mats: dict, w: np.ndarray) -> np.ndarray:
        """``L(ω)`` on lines ``w`` for each parameter set: (W, len(w), n, n)."""
        if "L_coef" in mats:
            powers = w[:, None] ** np.arange(mats["L_coef"].shape[1])[None, :]
            return np.einsum("kp,wpij->wkij", powers, mats["L_coef"])
        ref = mats["C"] if "C" in mats else mats["D"]
        L = np.zeros((ref.shape[0], w.size, *ref.shape[1:]))
        if "C" in mats:
            L = L + w[None, :, None, None] * mats["C"][:, None]
        if "D" in mats:
            L = L + mats["D"][:, None]
        return L

    def feasible(self, mats: dict) -> np.ndarray:
        """Boolean (W,): M positive definite and L PSD on the checked lines."""
        ok = np.linalg.eigvalsh(mats["M"])[:, 0] > 0
        lmin = np.linalg.eigvalsh(self._damping_L(mats, self.psd_lines))[..., 0].min(axis=-1)
        return ok & (lmin >= 0)

    def model(self, mats: dict, tri: bool = True) -> np.ndarray:
        """Model receptance: upper triangles (W, n_freq, T), or (W, n_freq, n, n)."""
        return receptance(
            self.w,
            mats["K"],
            mats["M"],
            C=mats.get("C"),
            D=mats.get("D"),
            L_coef=mats.get("L_coef"),
            tri=tri,
        )

    def pointwise(self, theta: np.ndarray) -> np.ndarray:
        """Log-likelihood per line (W, n_freq); ``-inf`` rows where the prior is zero."""
        theta = np.atleast_2d(theta)
        mats = self.layout.unpack(theta)
        ok = self.feasible(mats)
        out = np.full((theta.shape[0], self.w.size), -np.inf)
        if not ok.any():
            return out
        sub = {k: val[ok] for k, val in mats.items()}
        r2 = np.empty((int(ok.sum()), self.w.size))
        for start in range(0, r2.shape[0], _CHUNK):  # chunks stay in cache
            part = {k: val[start : start + _CHUNK] for k, val in sub.items()}
            try:
                e = self.model(part) - self.c[None]
            except np.linalg.LinAlgError:  # a defective or singular set: zero density
                r2[start : start + _CHUNK] = np.inf
                continue
            r2[start : start + _CHUNK] = np.einsum("wkt,kt->wk", e.real**2 + e.imag**2, self.prec)
        r2[~np.isfinite(r2)] = np.inf
        r2 = r2 + self.misfit0[None]
        ll = self.log_norm[None] - r2
        if self.layout.log_scale:
            # log s2 = 2 log s, in log space: a walker far out in log s (s2 overflowing,
            # or inf * 0 for a misfit of inf) gets zero density, never NaN
            ls = sub["log_scale"][:, None]
            with np.errstate(over="ignore", invalid="ignore"):
                ll = self.log_norm[None] - r2 * np.exp(-2.0 * ls) - 2.0 * self.n_el * ls
            ll = np.where(np.isnan(ll), -np.inf, ll)
        out[ok] = ll
        return out

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """Log-posterior (up to a constant) of each parameter set: (W,)."""
        return self.pointwise(theta).sum(axis=-1)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Whitened real residuals of the upper triangles (W, 2·n_freq·T).

        ``½‖r‖²`` is the negative log-likelihood (s = 1) up to a θ-independent
        constant. No prior.
        """
        mats = self.layout.unpack(np.atleast_2d(theta))
        e = (self.model(mats) - self.c[None]) * np.sqrt(2.0 * self.prec)[None]
        return np.concatenate([e.real, e.imag], axis=-1).reshape(e.shape[0], -1)

    def _sensitivities(self, theta: np.ndarray):
        """Whitened ``G`` (F, T_res, T_par), residuals ẽ (F, T) and factors φ (F, B)."""
        mats = self.layout.unpack(np.atleast_2d(theta)[:1])
        H = self.model(mats, tri=False)[0]  # (F, n, n)
        a, b = np.triu_indices(self.layout.n)  # residual elements
        i, j = a, b  # parameter elements
        G = -(
            H[:, a[:, None], i[None, :]] * H[:, j[None, :], b[:, None]]
            + H[:, a[:, None], j[None, :]] * H[:, i[None, :], b[:, None]]
        )
        G *= np.where(i == j, 0.5, 1.0)[None, None, :]
        root = np.sqrt(2.0 * self.prec)
        G *= root[:, :, None]
        e = (H[:, a, b] - self.c) * root
        w = self.w
        phis = []
        for name, count in self.layout.blocks:
            if name == "K":
                phis.append(np.ones_like(w, dtype=complex))
            elif name == "M":
                phis.append(-(w**2) + 0j)
            elif name == "C":
                phis.append(1j * w)
            elif name == "D":
                phis.append(1j * np.ones_like(w))
            else:
                phis.extend(1j * w**p for p in range(count))
        return G, e, np.stack(phis, axis=1)

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """Analytic Jacobian of :meth:`residuals` for one parameter set (no ``log s``).

        ``∂H/∂θ = −H (∂S/∂θ) H``; for the symmetric pair ``(i, j)`` of a block with
        ``S = … + φ(ω)·X``, ``∂H_ab = −φ(ω)(H_ai H_jb + H_aj H_ib)`` (halved for
        ``i = j``), with ``φ = 1`` (K), ``−ω²`` (M), ``jω`` (C), ``j`` (D), ``jω^p``
        (``L_coef[p]``).

        Returns
        -------
        ndarray, shape (2·n_freq·T, n_par − [log s])
        """
        G, _, phi = self._sensitivities(theta)
        cols = []
        for c in range(phi.shape[1]):
            Jb = G * phi[:, c, None, None]
            cols.append(np.concatenate([Jb.real, Jb.imag], axis=1).reshape(-1, G.shape[-1]))
        return np.concatenate(cols, axis=1)

    def normal_equations(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``JᵀJ`` and ``Jᵀr`` of :meth:`jacobian` and :meth:`residuals`, without forming J.

        With complex ``J_k = G_k φ(ω_k)`` per line, ``JᵀJ = Re Σ_k J_kᴴ J_k`` and
        ``Jᵀr = Re Σ_k J_kᴴ ẽ_k``: one (T × T) product per line instead of a
        (2·n_freq·T × n_par) Jacobian.
        """
        G, e, phi = self._sensitivities(theta)
        Gh = np.conj(np.swapaxes(G, -1, -2))
        Q = np.matmul(Gh, G)  # (F, T, T)
        q = np.matmul(Gh, e[:, :, None])[..., 0]  # (F, T)
        B, T = phi.shape[1], G.shape[-1]
        pp = np.conj(phi)[:, :, None] * phi[:, None, :]  # (F, B, B)
        A = np.tensordot(pp, Q, axes=(0, 0)).real  # (B, B, T, T)
        A = np.transpose(A, (0, 2, 1, 3)).reshape(B * T, B * T)
        g = np.tensordot(np.conj(phi), q, axes=(0, 0)).real.reshape(B * T)
        return A, g


def dsm_data(H: np.ndarray, sigma0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper triangle of the symmetrised ``Imag H⁻¹`` and its first-order variance.

    With ``δS = −S δH S`` and independent circular complex noise ``δH_ab`` of variance
    ``σ_ab²``, ``½(δS_ij + δS_ji) = −Σ_ab d_ab δH_ab`` with
    ``d_ab = ½(S_ia S_bj + S_ja S_bi)``, so ``Var(Imag ½(δS_ij + δS_ji)) = ½ Σ_ab |d_ab|² σ_ab²``.

    Returns
    -------
    y, var : ndarray, shape (n_freq, n(n+1)/2)
    """
    n = H.shape[-1]
    S = np.linalg.inv(H)
    iu = np.triu_indices(n)
    L = 0.5 * (S + np.swapaxes(S, -1, -2)).imag
    Si, Sj = S[:, iu[0], :], S[:, iu[1], :]  # (F, T, n): rows i and j of S
    ScT = np.swapaxes(S, -1, -2)  # S_bj = ScT[j, b]
    Ti, Tj = ScT[:, iu[0], :], ScT[:, iu[1], :]  # (F, T, n): columns i and j of S
    d = 0.5 * (Si[:, :, :, None] * Tj[:, :, None, :] + Sj[:, :, :, None] * Ti[:, :, None, :])
    var = 0.5 * np.einsum("ktab,kab->kt", np.abs(d) ** 2, sigma0**2)
    return L[:, iu[0], iu[1]], var


class DSMLikelihood:
    """Gaussian likelihood of the symmetrised ``L_obs`` for the linear damping models.

    Parameters
    ----------
    y, var : ndarray, shape (n_freq, T)
        Data and first-order variances from :func:`dsm_data`.
    w : ndarray, shape (n_freq,)
    layout : Layout
        Damping blocks only (and ``log s`` where the noise is unknown).
    model : str
        Damping model, for the regression basis.
    order : int or None

    Notes
    -----
    The prior is flat on every element (no PSD constraint), so with known noise the
    posterior is exactly Gaussian (see :mod:`bayesdsm.posterior.exact`).
    """

    def __init__(self, y, var, w, layout: Layout, model: str, order: int | None):
        self.y, self.var, self.w, self.layout = y, var, w, layout
        self.X = basis(w, model, order)  # (F, P)
        self.log_norm = -0.5 * np.sum(_LOG_2PI + np.log(var), axis=-1)  # (F,)
        self.n_obs = y.size

    def coefficients(self, theta: np.ndarray) -> np.ndarray:
        """Regression coefficients (W, P, T) of each parameter set."""
        T, P = self.y.shape[1], self.X.shape[1]
        return theta[:, : P * T].reshape(theta.shape[0], P, T)

    def pointwise(self, theta: np.ndarray) -> np.ndarray:
        """Log-likelihood per line (W, n_freq)."""
        theta = np.atleast_2d(theta)
        r2 = (self.y[None] - np.matmul(self.X[None], self.coefficients(theta))) ** 2 / self.var[None]
        r2 = r2.sum(axis=-1)
        if not self.layout.log_scale:
            return self.log_norm[None] - 0.5 * r2
        s2 = np.exp(2.0 * theta[:, -1])[:, None]
        return self.log_norm[None] - 0.5 * r2 / s2 - 0.5 * self.y.shape[1] * np.log(s2)

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """Log-posterior (up to a constant) of each parameter set: (W,)."""
        return self.pointwise(theta).sum(axis=-1)
