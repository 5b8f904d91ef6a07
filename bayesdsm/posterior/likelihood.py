"""Log-likelihoods and log-priors, vectorised over parameter sets (walkers) and lines.

``FRFLikelihood``: complex Gaussian on the measured receptance,
``H_obs = H(θ) + e``, ``E|e|² = σ²`` per element and line (real and imaginary parts
each ``σ²/2``). ``DSMLikelihood``: Gaussian on the upper triangle of the symmetrised
``L_obs = Imag H_obs⁻¹`` with the first-order variance of ``δS = −S δH S``. Where the
noise is unknown, ``σ = s·σ₀`` with ``log s`` a parameter (flat prior on ``log s``).
``ErrorModelLikelihood``: the same complex Gaussian with ``σ(η)`` of an error model of
:mod:`bayesdsm.model.error_models`, ``η`` sampled with the matrices.
"""

from __future__ import annotations

import numpy as np

from ..model import damping
from ..model.error_models import ErrorModel, complex_normal_loglik
from ..model.forward import FRFModel, Misfit
from ..model.layout import Layout
from ..model.noise_model import Diagonal, DiagonalNoise, loglik

__all__ = ["FRFLikelihood", "ErrorModelLikelihood", "DSMLikelihood"]

_LOG_2PI = np.log(2.0 * np.pi)
_CHUNK = 64  # parameter sets per synthesis call


def per_chunk(sub: dict, n_lines: int, misfit, fail: float) -> np.ndarray:
    """``misfit(part, rows)`` of every parameter set in chunks of ``_CHUNK``: (W, n_lines).

    ``sub``: the feasible sets' matrices (each (W, ...)); ``rows``: the chunk's slice of
    them. A defective or singular set (``LinAlgError``) and any non-finite value give
    ``fail`` (``inf`` for a misfit, ``-inf`` for a log-likelihood). Chunks keep the
    synthesis in cache.
    """
    W = next(iter(sub.values())).shape[0]
    out = np.empty((W, n_lines))
    for start in range(0, W, _CHUNK):
        rows = slice(start, start + _CHUNK)
        try:
            out[rows] = misfit({k: val[rows] for k, val in sub.items()}, rows)
        except np.linalg.LinAlgError:  # a defective or singular set: zero density
            out[rows] = fail
    out[~np.isfinite(out)] = fail
    return out


class FRFLikelihood(Misfit):
    """Complex Gaussian likelihood of the receptance, with physical priors.

    The engine's :class:`~bayesdsm.model.forward.Misfit` of the upper triangle (the
    symmetric-pair reduction of the diagonal error model) plus the priors.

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
        Circular frequencies on which ``L(ω)`` must be positive semidefinite
        (``DampingModel.psd_lines``: the band's ends for the linear models; a grid for
        ``poly``).
    decay : float
        ``1/τ`` of a known exponential window on the records (1/s): the model is
        evaluated at ``s = 1/τ + jω`` (:class:`~bayesdsm.model.forward.FRFModel`), so that
        the parameters are the structure's matrices; 0 for none.

    Notes
    -----
    Priors: flat on every free element, restricted to ``M`` positive definite and
    ``L(ω)`` positive semidefinite on ``psd_lines`` (hard constraints); flat on
    ``log s``.
    """

    def __init__(self, H, w, sigma0, layout: Layout, psd_lines, decay: float = 0.0):
        noise = DiagonalNoise(sigma0)
        self.sigma0 = sigma0
        c, self.prec, self.misfit0 = noise.symmetric_pairs(H)
        super().__init__(FRFModel(layout, w, decay), c, Diagonal(np.sqrt(2.0 * self.prec)))
        self.c = c
        self.log_norm = noise.log_norm
        self.H = H
        self.n_el = noise.n_el
        self.w = w
        self.layout = layout
        self.damping = damping.of_blocks(layout.blocks)
        self.psd_lines = np.asarray(psd_lines, dtype=float)
        self.n_obs = H.size

    def feasible(self, mats: dict) -> np.ndarray:
        """Boolean (W,): M positive definite and L PSD on the checked lines."""
        ok = np.linalg.eigvalsh(mats["M"])[:, 0] > 0
        lmin = np.linalg.eigvalsh(self.damping.L(mats, self.psd_lines))[..., 0].min(axis=-1)
        return ok & (lmin >= 0)

    def pointwise(self, theta: np.ndarray) -> np.ndarray:
        """Log-likelihood per line (W, n_freq); ``-inf`` rows where the prior is zero."""
        theta = np.atleast_2d(theta)
        mats = self.layout.unpack(theta)
        ok = self.feasible(mats)
        out = np.full((theta.shape[0], self.w.size), -np.inf)
        if not ok.any():
            return out
        sub = {k: val[ok] for k, val in mats.items()}

        def misfit(part, rows):
            e = self.model.receptance(part) - self.c[None]
            return np.einsum("wkt,kt->wk", e.real**2 + e.imag**2, self.prec)

        r2 = per_chunk(sub, self.w.size, misfit, np.inf) + self.misfit0[None]
        log_s = sub["log_scale"][:, None] if self.layout.log_scale else None
        out[ok] = loglik(self.log_norm, r2, self.n_el, log_s)
        return out

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """Log-posterior (up to a constant) of each parameter set: (W,)."""
        return self.pointwise(theta).sum(axis=-1)


class ErrorModelLikelihood(FRFLikelihood):
    """Complex Gaussian likelihood of the receptance with an error model ``σ(η)``.

    ``θ = (matrices, η)``: the layout's ``n_par`` entries, then the error model's ``k``.
    The whitened residual of :class:`FRFLikelihood` (for the fit of the matrices) is
    that of the error model at ``eta_hat``; :meth:`pointwise` uses each set's own ``η``
    on all ``n²`` elements (no symmetric-pair reduction: with ``σ_ij ≠ σ_ji`` it would
    depend on ``η``).

    Parameters
    ----------
    H, w, layout, psd_lines, decay
        As :class:`FRFLikelihood` (``layout`` without ``log s``).
    error : ErrorModel
        The error model (on ``|H|`` of these data).
    eta_hat : ndarray, shape (k,)
        Its parameters at the mode.

    Notes
    -----
    Priors: those of :class:`FRFLikelihood` on the matrices; flat on ``η`` inside the
    error model's box (:mod:`bayesdsm.model.error_models`).
    """

    def __init__(self, H, w, layout: Layout, psd_lines, error: ErrorModel, eta_hat, decay: float = 0.0):
        super().__init__(H, w, error.sigma(eta_hat), layout, psd_lines, decay)
        self.error = error
        self.n_theta = layout.n_par
        self.full = error.pair.ravel()  # upper-triangle index of every element, row-major
        self.Hflat = H.reshape(H.shape[0], -1)

    def pointwise(self, theta: np.ndarray) -> np.ndarray:
        """Log-likelihood per line (W, n_freq); ``-inf`` rows where the prior is zero."""
        theta = np.atleast_2d(theta)
        mats = self.layout.unpack(theta[:, : self.n_theta])
        eta = theta[:, self.n_theta :]
        ok = self.feasible(mats) & self.error.inside(eta)
        out = np.full((theta.shape[0], self.w.size), -np.inf)
        if not ok.any():
            return out
        sub = {k: val[ok] for k, val in mats.items()}
        eta = eta[ok]

        def loglik_(part, rows):
            e = self.Hflat[None] - self.model.receptance(part)[..., self.full]  # (w, F, n²)
            lv = self.error.log_var(eta[rows])
            lv = lv.reshape(*lv.shape[:-2], -1)
            return complex_normal_loglik(e.real**2 + e.imag**2, lv).sum(axis=-1)

        out[ok] = per_chunk(sub, self.w.size, loglik_, -np.inf)
        return out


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
        self.X = damping.get(model).basis(w, order)  # (F, P)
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
