"""The ``"hann"`` error model of ``identify(noise=None)``: a Hann window's bias, record unknown.

An H1 estimate from a random test with the Hann window on force and response is, for
a force spectrum flat over the window's kernel, the structure's FRF seen through the
window's power kernel (:mod:`bayesdsm.posterior.estimate_likelihood`): the kernel
smooths every resonance, and its peaks come out lower and wider, which reads as extra
damping. Given the :class:`~bayesdsm.testsim.FRFEstimate`, the record length
``T = nperseg/fs`` is known and the bias is modelled there. Given ``H`` alone it is not,
so this model samples it: the mean is the model FRF convolved with the Hann kernel of
record length ``T`` (exactly, in the pole–residue form:
:func:`~bayesdsm.posterior.estimate_likelihood.hann_pole_factors`), ``η = (b, log r,
log T)`` with the mixture's ``σ² = σ_i(f)² + r²|H|²`` for the scatter about that mean
(:class:`~bayesdsm.model.error_models.Mixture`: output noise smooth in frequency, a
relative part for the leakage variance at the resonances).

Prior on ``log T``: flat on ``[log(1/Δf), log(RECORD_SPAN/Δf)]``, ``Δf`` the finest line
spacing of the data (a record of length ``T`` gives lines ``1/T`` apart, so no DFT
estimate has ``T < 1/Δf``); at the top the kernel is ``RECORD_SPAN`` (1000) times
narrower than the line spacing and the bias nil (``T → ∞`` is no bias). A mode within
``EDGE`` of the top (the data show no bias) is refused (``ValueError``) and the choice
passes the model over, as :func:`~bayesdsm.posterior.noise_choice.error_mode` does for
a level on its box's edge.

The model competes with the others by block PSIS-LOO (:func:`.noise_choice.select`);
``θ = (matrices, b, log r, log T)``. Approximations: the kernel acts on the receptance
(an accelerance estimate is smoothed before its conversion, a difference of relative
order ``Δf/f`` across the kernel); the force spectrum is flat over the kernel; the
windowed continuous model (the sampled window differs by ~``(f/fs)²``).
"""

from __future__ import annotations

import numpy as np

from ..model.error_models import ErrorModel, complex_normal_loglik, fisher, fit_eta, make
from ..model.fit import sqrt_cov_scaled
from ..model.layout import Layout
from .estimate_likelihood import hann_pole_factors
from .likelihood import FRFLikelihood

__all__ = ["HannBias", "HannBiasLikelihood", "hann_mode", "record_box", "RECORD_SPAN"]

#: Ratio of the largest to the smallest record length of the prior (module docstring).
RECORD_SPAN = 1000.0
#: Fraction of the ``log T`` box within which a mode counts as on its top edge.
EDGE = 0.02
#: Record lengths of the profile search, log-spaced over the box.
N_GRID = 9
_ALTERNATE = 4  # largest number of (matrices and T, η) alternations
_ETA_TOL = 1e-3
_ETA_SD_MAX = 0.5  # as noise_choice: cap on a weakly informed level's Laplace sd
_STEP = 1e-6  # central-difference step, relative to each parameter's block scale
_STEP_LOG_T = 1e-5


def record_box(freqs: np.ndarray) -> tuple[float, float]:
    """Prior box ``(lo, hi)`` of ``log T`` (T in s) for lines ``freqs`` (Hz).

    ``lo = log(1/Δf)`` with ``Δf`` the finest line spacing; ``hi = lo + log RECORD_SPAN``.
    """
    df = float(np.min(np.diff(np.asarray(freqs, dtype=float))))
    lo = -np.log(df * (1.0 + 1e-9))
    return lo, lo + np.log(RECORD_SPAN)


class HannBias:
    """An error model ``σ(η)`` whose parameters are followed by ``log T``.

    The interface of :class:`~bayesdsm.model.error_models.ErrorModel` that sampling,
    the choice and the model check use (``k``, ``lo``, ``hi``, ``log_var``, ``sigma``,
    ``inside``): ``η = (η_base, log T)``; ``σ`` is the base model's.
    """

    name = "hann"

    def __init__(self, base: ErrorModel, box: tuple[float, float]) -> None:
        self.base = base
        self.lo = np.append(base.lo, box[0])
        self.hi = np.append(base.hi, box[1])
        self.pair = base.pair

    @property
    def k(self) -> int:
        """Number of noise parameters (the base model's and ``log T``)."""
        return int(self.lo.size)

    def log_var(self, eta: np.ndarray) -> np.ndarray:
        """``log σ²`` (..., n_freq, n, n) of ``eta (..., k)``."""
        return self.base.log_var(np.asarray(eta)[..., :-1])

    def sigma(self, eta: np.ndarray) -> np.ndarray:
        """``σ`` (receptance) of ``eta``."""
        return np.exp(0.5 * self.log_var(eta))

    def inside(self, eta: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: inside the prior's box."""
        return np.all((eta >= self.lo) & (eta <= self.hi), axis=-1)


def smoothed(mats: dict, w: np.ndarray, log_T: np.ndarray) -> np.ndarray:
    """Receptance seen through the Hann kernel of record length ``exp(log_T)``: (W, F, n²).

    ``mats``: batches ``(W, n, n)`` of ``M``, ``K`` and ``C`` (viscous); ``log_T (W,)``.
    Rows whose pole–residue form fails are NaN.
    """
    from ..modal.decomposition import pole_residue

    W, n = mats["K"].shape[0], mats["K"].shape[-1]
    out = np.full((W, w.size, n * n), np.nan + 0j)
    try:
        pr = pole_residue(mats["M"], mats["K"], mats.get("C"))
    except (np.linalg.LinAlgError, ValueError):
        return out
    R = (pr.left[:, :, :, None] * pr.right[:, :, None, :]).reshape(W, 2 * n, n * n)
    T = np.exp(np.broadcast_to(np.asarray(log_T, dtype=float), (W,)))
    return hann_pole_factors(pr.poles, w, T) @ R


class HannBiasLikelihood:
    """Complex Gaussian likelihood of ``H`` about its Hann-smoothed model.

    ``θ = (matrices (layout.n_par), η of the error model, log T)``; the residual is
    ``H − K_T * H(θ)`` on all ``n²`` elements, its variance the error model's.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Measured receptance (m/N).
    w : ndarray, shape (n_freq,)
        rad/s.
    layout : Layout
        Blocks ``K``, ``M``, ``C`` (viscous), no ``log s``.
    psd_lines : ndarray
        rad/s on which ``C`` must be PSD (the priors of :class:`FRFLikelihood`).
    error : HannBias
        The error model with ``log T`` last.

    Notes
    -----
    Priors: :class:`FRFLikelihood`'s on the matrices (``M`` PD, ``L`` PSD); flat on
    ``η`` and ``log T`` inside their box.
    """

    feasible = FRFLikelihood.feasible

    def __init__(self, H, w, layout: Layout, psd_lines, error: HannBias) -> None:
        from ..model import damping

        names = [b for b, _ in layout.blocks]
        if names != ["K", "M", "C"] or layout.log_scale:
            raise ValueError(f"the Hann bias model is for K, M, C only; layout has {names}")
        self.H, self.w, self.layout, self.error = H, w, layout, error
        self.Hflat = H.reshape(H.shape[0], -1)
        self.n_theta = layout.n_par
        self.damping = damping.of_blocks(layout.blocks)
        self.psd_lines = np.asarray(psd_lines, dtype=float)
        self.n_obs = H.size

    def model_frf(self, theta: np.ndarray) -> np.ndarray:
        """Hann-smoothed model (W, n_freq, n²) of ``theta (W, n_theta + k)``."""
        theta = np.atleast_2d(theta)
        return smoothed(self.layout.unpack(theta[:, : self.n_theta]), self.w, theta[:, -1])

    def pointwise(self, theta: np.ndarray) -> np.ndarray:
        """Log-likelihood per line (W, n_freq); ``-inf`` rows where the prior is zero."""
        theta = np.atleast_2d(theta)
        mats = self.layout.unpack(theta[:, : self.n_theta])
        eta = theta[:, self.n_theta :]
        ok = self.feasible(mats) & self.error.inside(eta)
        out = np.full((theta.shape[0], self.w.size), -np.inf)
        for i in range(0, theta.shape[0], 64):
            rows = np.flatnonzero(ok[i : i + 64]) + i
            if rows.size == 0:
                continue
            e = self.Hflat[None] - self.model_frf(theta[rows])
            lv = self.error.log_var(eta[rows])
            lv = lv.reshape(*lv.shape[:-2], -1)
            ll = complex_normal_loglik(e.real**2 + e.imag**2, lv).sum(axis=-1)
            out[rows] = np.where(np.isfinite(ll), ll, -np.inf)
        return out

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """Log-posterior (up to a constant) of each parameter set: (W,)."""
        return self.pointwise(theta).sum(axis=-1)


class _Fit:
    """Whitened residuals of ``x = (matrices, log T)`` at a fixed ``σ``, and their fit."""

    def __init__(self, lik: HannBiasLikelihood, sigma: np.ndarray, scale: np.ndarray) -> None:
        self.lik = lik
        self.inv = (np.sqrt(2.0) / sigma).reshape(sigma.shape[0], -1)  # (F, n²)
        self.step = np.append(_STEP * scale, _STEP_LOG_T)

    def _theta(self, X: np.ndarray) -> np.ndarray:
        """``(W, P+1)`` → ``θ`` rows with a placeholder ``η`` (unused by the model)."""
        k = self.lik.error.k - 1
        return np.concatenate([X[:, :-1], np.zeros((X.shape[0], k)), X[:, -1:]], axis=1)

    def residuals(self, X: np.ndarray) -> np.ndarray:
        """Real whitened residuals (W, 2·F·n²) with ``½‖r‖² = Σ|e|²/σ²``."""
        e = (self.lik.model_frf(self._theta(np.atleast_2d(X))) - self.lik.Hflat[None]) * self.inv
        return np.concatenate([e.real, e.imag], axis=-1).reshape(e.shape[0], -1)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Central-difference Jacobian (2·F·n², P+1), all columns in one batch."""
        h = self.step
        X = np.concatenate([x + np.diag(h), x - np.diag(h)])
        r = self.residuals(X)
        P = x.size
        return ((r[:P] - r[P:]) / (2.0 * h[:, None])).T

    def solve(self, x0: np.ndarray, free_T: bool = True) -> np.ndarray:
        """Least squares from ``x0`` (``log T`` fixed unless ``free_T``), inside the box."""
        from scipy.optimize import least_squares

        lo, hi = self.lik.error.lo[-1], self.lik.error.hi[-1]
        if free_T:
            fun = lambda x: self.residuals(x[None])[0]  # noqa: E731
            jac = self.jacobian
            lb = np.full(x0.size, -np.inf)
            ub = np.full(x0.size, np.inf)
            lb[-1], ub[-1] = lo, hi
            res = least_squares(fun, x0, jac=jac, bounds=(lb, ub), x_scale=np.abs(self.step) / _STEP,
                                method="trf", max_nfev=200)  # fmt: skip
            return res.x
        t = x0[-1]
        fun = lambda y: self.residuals(np.append(y, t)[None])[0]  # noqa: E731
        jac = lambda y: self.jacobian(np.append(y, t))[:, :-1]  # noqa: E731
        res = least_squares(fun, x0[:-1], jac=jac, x_scale=self.step[:-1] / _STEP, method="lm",
                            max_nfev=200)  # fmt: skip
        return np.append(res.x, t)

    def cost(self, x: np.ndarray) -> float:
        """``½‖r‖²``."""
        return 0.5 * float(np.sum(self.residuals(x[None]) ** 2))


def hann_mode(H, f, w, layout: Layout, dm, theta0: np.ndarray, decay: float = 0.0):
    """Joint mode of the matrices, the mixture's ``η`` and ``log T``, and its Laplace root.

    ``layout``: the matrices only (no ``log s``); ``theta0``: their start (the relative
    model's mode). The record length starts from the best of :data:`N_GRID` values
    log-spaced over its box (the matrices refitted at each); then the matrices with
    ``log T`` (least squares at fixed ``σ``) alternate with the maximum-likelihood
    ``η`` given the residuals, until ``η`` moves less than 1e-3 (at most 4 times).

    Returns
    -------
    Candidate
        ``name = "hann"``, ``error`` a :class:`HannBias`, ``bias`` the modelled bias
        ``K_T * H(θ̂) − H(θ̂)`` at the mode (n_freq, n, n).

    Raises
    ------
    ValueError
        With an exponential window (``decay``), a non-viscous layout, or a mode with
        ``T`` on the top of its box (no bias) or an ``η`` on its box's edge.
    """
    from ..model.forward import FRFModel
    from .noise_choice import Candidate, _projected, refuse_on_edge

    if decay:
        raise ValueError("the Hann bias model and an exponential response window together")
    base = make("mixture", np.abs(H), f)
    box = record_box(f)
    err = HannBias(base, box)
    lik = HannBiasLikelihood(H, w, layout, dm.psd_lines(w), err)
    theta = np.asarray(theta0, dtype=float)
    scale = layout.block_scale(theta)
    Hm = FRFModel(layout, w).receptance(layout.unpack(theta[None]), full=True)[0]
    eta = fit_eta(base, np.abs(H - Hm) ** 2)
    x = np.append(theta, box[1])
    for it in range(_ALTERNATE):
        fit = _Fit(lik, base.sigma(eta), scale)
        if it == 0:  # the profile over a grid of T: the cost is not convex in log T
            best = None
            for t in np.linspace(box[0], box[1], N_GRID):
                y = fit.solve(np.append(x[:-1], t), free_T=False)
                c = fit.cost(y)
                if best is None or c < best[0]:
                    best = (c, y)
            x = best[1]
        x = fit.solve(x)
        e = lik.Hflat - lik.model_frf(np.concatenate([x[:-1], eta, x[-1:]])[None])[0]
        new = fit_eta(base, (np.abs(e) ** 2).reshape(H.shape), eta)
        moved = float(np.max(np.abs(new - eta)))
        eta = new
        if moved < _ETA_TOL:
            break
    if box[1] - x[-1] < EDGE * (box[1] - box[0]):
        raise ValueError(
            f"no Hann bias: the record length's mode ({np.exp(x[-1]):.3g} s) is at the top of its prior"
        )
    refuse_on_edge("hann", base, eta)
    theta_hat = np.concatenate([x[:-1], eta, x[-1:]])
    if not np.isfinite(lik(theta_hat))[0]:  # noise pulls the damping off the cone
        mats = _projected(layout, dm, w, x[:-1])
        theta_hat[: layout.n_par] = mats
        if not np.isfinite(lik(theta_hat))[0]:
            raise ValueError("the hann model's mode has net negative damping")
    # Laplace: Gauss–Newton in (matrices, log T), η orthogonal (as error_mode)
    fit = _Fit(lik, base.sigma(eta), scale)
    J = fit.jacobian(np.append(theta_hat[: layout.n_par], theta_hat[-1]))
    s = np.append(scale, 1.0)
    cov_x = np.linalg.pinv((J * s).T @ (J * s), hermitian=True) / np.outer(s, s)
    cov_e = np.linalg.pinv(fisher(base, eta), hermitian=True)
    sd = np.minimum(np.sqrt(np.clip(np.diag(cov_e), 0.0, None)), _ETA_SD_MAX)
    corr = cov_e / np.outer(np.sqrt(np.diag(cov_e)), np.sqrt(np.diag(cov_e)))
    P, k = layout.n_par, base.k
    cov = np.zeros((P + k + 1, P + k + 1))
    ix = np.r_[np.arange(P), P + k]
    cov[np.ix_(ix, ix)] = cov_x
    cov[P : P + k, P : P + k] = corr * np.outer(sd, sd)
    root = sqrt_cov_scaled(cov, np.sqrt(np.clip(np.diag(cov), 1e-300, None)))
    Hs = lik.model_frf(theta_hat[None])[0].reshape(H.shape)
    H0 = FRFModel(layout, w).receptance(layout.unpack(theta_hat[None, :P]), full=True)[0]
    cand = Candidate("hann", lik, theta_hat, root, err, err.k)
    cand.bias = Hs - H0
    return cand
