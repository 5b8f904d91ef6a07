"""The criticism models' extension point on the engine (:mod:`bayesdsm.model`).

Every model is the viscous base ``S(s) = K + s²M + sC`` (``s = jω``, or ``s = σ + jω``
when a known exponential window of time constant ``1/σ`` was applied) on all ``n²``
elements, plus the few parameters of one effect. Parameters are scaled to order one:
the base vector is the engine's layout of ``M/s_M``, ``K/s_K`` and ``C/s_C``; an effect
appends its own. An effect is

- its extra parameters (``n_extra``), starts (``initial``, ``refine``) and estimates;
- a change of the dynamic stiffness (``delta_S``) and/or of the observed receptance
  (``observe`` with its derivative ``observe_jvp``), or a whole forward map;
- optionally the analytic Jacobian columns of its parameters (``extra_jacobian``);
  otherwise finite differences of the forward map in those columns only.

The base columns use the analytic ``∂H = −H ∂S H``. The fit, the Laplace covariance
and draws, and the noise floor are the engine's (:mod:`bayesdsm.model.fit`,
:mod:`bayesdsm.model.noise_model`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._linalg import inv
from ..model.fit import laplace_cov, laplace_draws, least_squares, levenberg_marquardt
from ..model.fit import positive_definite as _pd
from ..model.forward import FRFModel, unwindow
from ..model.layout import Layout
from ..model.noise_model import Diagonal, DiagonalNoise, level2, loglik

#: Forward-difference step on the order-one scaled parameters (≈ √ε).
FD_STEP = 1.5e-8
#: Prior standard deviation of every scaled parameter (see :func:`fit`).
PRIOR_SD = 1.0
#: Tolerances of the fit: relative gain of the cost and relative step.
FTOL = XTOL = 1e-9
#: Iterations of each Levenberg–Marquardt run and re-whitened rounds of a fit: a budget
#: of about 100 iterations (a model whose own parameters the data leave flat, such as a
#: hidden mode that is not there, crawls along the flat valley and stops on it).
MAX_ITER, ROUNDS = 50, 1
_BAD = 1e150  # residual of a parameter vector whose model cannot be evaluated


@dataclass(frozen=True, eq=False)
class Data:
    """Validated measurement and the fixed quantities every model uses.

    Attributes
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Receptance (m/N).
    freqs, omega : ndarray, shape (n_freq,)
        Lines in Hz and rad/s.
    s : ndarray, shape (n_freq,), complex
        Laplace variable of each line: ``jω`` or ``σ + jω`` (known exponential window).
    w : ndarray, shape (n_freq, n, n)
        Inverse noise scale of each element: ``1/|H|`` or ``1/shape`` when the noise is
        unknown (the level ``r`` is then a parameter), else ``1/σ`` with ``r = 1`` fixed.
    noise_known : bool
    scales : dict
        ``"M"``, ``"K"``, ``"C"``: typical magnitudes used to scale the parameters;
        ``"wbar"``: the reference line (rad/s) of laws in ω, fixed for every subset.
    kind : str
        The measured quantity (``"receptance"``, ``"mobility"``, ``"accelerance"``):
        what a record truncates (see :mod:`bayesdsm.criticism.leakage`).
    error_model : str
        What ``1/w`` is: ``"relative"`` (``|H|``), ``"given"`` (the noise σ), or an
        estimate's error shape (``"estimate"``, ``"range"``: :mod:`.error_shape`),
        whose level is then estimated as the relative one is.
    dt : float
        Sampling interval (s) of the records when known (an estimate's ``1/fs``), else
        0: the truncated tail of a record is then a sum over samples
        (:mod:`bayesdsm.criticism.leakage`).
    pulse_var : ndarray, shape (n,), or None
        Each input's hit duration as the variance of its force pulse about its centre
        (s²), when the estimate gives it (:func:`bayesdsm.criticism.leakage.pulse_variance`).
    """

    H: np.ndarray
    freqs: np.ndarray
    omega: np.ndarray
    s: np.ndarray
    w: np.ndarray
    noise_known: bool
    scales: dict
    kind: str = "receptance"
    error_model: str = "relative"
    dt: float = 0.0
    pulse_var: np.ndarray | None = None

    def subset(self, lines: np.ndarray) -> Data:
        """The same measurement on the lines ``lines`` only (scales unchanged)."""
        return replace(
            self,
            H=self.H[lines],
            freqs=self.freqs[lines],
            omega=self.omega[lines],
            s=self.s[lines],
            w=self.w[lines],
        )

    @property
    def n(self) -> int:
        """Number of dofs."""
        return self.H.shape[-1]

    @property
    def nt(self) -> int:
        """Number of entries of a symmetric ``n × n`` matrix's upper triangle."""
        return self.n * (self.n + 1) // 2

    @property
    def layout(self) -> Layout:
        """The base parameters' layout: ``M``, ``K``, ``C``."""
        return Layout(self.n, (("M", 1), ("K", 1), ("C", 1)), False)

    @property
    def base_scale(self) -> np.ndarray:
        """Scale of each base parameter, shape ``(3 n(n+1)/2,)``."""
        return self.layout.per_block(self.scales)


def base_mats(X: np.ndarray, data: Data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M, K, C`` of shape ``(B, n, n)`` from parameter vectors ``X`` ``(B, P)``."""
    sc = data.base_scale
    mats = data.layout.unpack(X[:, : sc.size] * sc)
    return mats["M"], mats["K"], mats["C"]


def base_x(M: np.ndarray, K: np.ndarray, C: np.ndarray, data: Data) -> np.ndarray:
    """Scaled base parameter vector ``(3 n(n+1)/2,)`` of (symmetrised) ``M, K, C``."""
    return data.layout.pack({"M": M, "K": K, "C": C}) / data.base_scale


def stiffness(M: np.ndarray, K: np.ndarray, C: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Dynamic stiffness ``K + s²M + sC``, shape ``(B, n_freq, n, n)`` complex."""
    s3 = s[None, :, None, None]
    return K[:, None] + s3**2 * M[:, None] + s3 * C[:, None]


class Effect:
    """The base viscous model; effects subclass it and add parameters.

    Attributes
    ----------
    name : str
        Effect name of the contract (``"none"`` for the base model).
    location : tuple of int
        Dofs or channels the effect acts on (may be empty).
    nests : tuple of str
        Names of simpler effects this model contains as a special case.
    damping : str
        The structure's damping model in ``identify``'s vocabulary.
    """

    name = "none"
    nests: tuple[str, ...] = ()
    damping = "viscous"

    def __init__(self, data: Data, location: tuple[int, ...] = ()) -> None:
        self.data = data
        self.location = tuple(int(i) for i in location)
        self.model = FRFModel(
            data.layout, data.omega, float(data.s[0].real), elements="all", synthesis="solve"
        )
        self.whiten = Diagonal(np.sqrt(2.0) * data.w.reshape(data.w.shape[0], -1))

    # --- what an effect defines ------------------------------------------------------
    @property
    def n_extra(self) -> int:
        """Number of parameters added to the base model."""
        return 0

    @property
    def n_params(self) -> int:
        """Total number of parameters."""
        return 3 * self.data.nt + self.n_extra

    def extra(self, X: np.ndarray) -> np.ndarray:
        """The effect's own (scaled) parameters, shape ``(B, n_extra)``."""
        return X[:, 3 * self.data.nt :]

    def delta_S(self, X: np.ndarray) -> np.ndarray | None:
        """The effect's change of ``S``, ``(B, n_freq, n, n)`` (``None``: none)."""
        return None

    def observe(self, H: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The measured receptance of the structure's ``H`` ``(B, n_freq, n, n)``."""
        return H

    def observe_jvp(self, H: np.ndarray, dH: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Derivative of :meth:`observe` at one set: ``dH`` ``(n_freq, n, n, k)`` mapped."""
        return dH

    def extra_jacobian(self, x: np.ndarray, H: np.ndarray) -> np.ndarray | None:
        """Analytic ``∂H_obs/∂extra`` ``(n_freq, n, n, n_extra)`` (``None``: differences).

        ``H``: the structure's receptance at ``x`` (before :meth:`observe`).
        """
        return None

    def initial(self, xb: np.ndarray) -> list[np.ndarray]:
        """Starting vectors for the fit, given the fitted base parameters ``xb``."""
        return [np.concatenate([xb, np.zeros(self.n_extra)])]

    def refine(self, x: np.ndarray) -> np.ndarray:
        """Improve a screened start before the final fit (default: unchanged)."""
        return x

    def estimate(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Physical estimates of the contract's keys, each ``(B,)``, from draws ``X``."""
        return {}

    def posterior_vars(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Extra posterior variables ``name -> (B, ...)`` for the DataTree."""
        return self.estimate(X)

    def L(self, X: np.ndarray) -> np.ndarray:
        """Model ``L(ω)`` of the structure (without the measurement effect), ``(B, F, n, n)``."""
        _, _, C = base_mats(X, self.data)
        return self.data.omega[None, :, None, None] * C[:, None]

    # --- the forward map and its Jacobian -------------------------------------------
    def structure(self, X: np.ndarray) -> np.ndarray:
        """The structure's receptance ``(S + ΔS)⁻¹``, ``(B, n_freq, n, n)``."""
        M, K, C = base_mats(X, self.data)
        S = stiffness(M, K, C, self.data.s)
        dS = self.delta_S(X)
        return inv(S if dS is None else S + dS)

    def forward(self, X: np.ndarray) -> np.ndarray:
        """Receptance ``(B, n_freq, n, n)`` of parameter vectors ``X`` ``(B, P)``."""
        return self.observe(self.structure(X), X)

    def jacobian_H(self, x: np.ndarray) -> np.ndarray:
        """``∂H_obs/∂x`` of one set, ``(n_freq, n, n, P)`` complex.

        Base columns analytic (``−H ∂S H``, through :meth:`observe_jvp`); the effect's
        columns from :meth:`extra_jacobian` or forward differences of :meth:`forward`.
        """
        F, n = self.data.omega.size, self.data.n
        H = self.structure(x[None])[0]
        base = (self.model.jacobian(H) * self.data.base_scale).reshape(F, n, n, -1)
        base = self.observe_jvp(H, base, x)
        if not self.n_extra:
            return base
        ext = self.extra_jacobian(x, H)
        if ext is None:
            ext = fd_jacobian(self, x, np.arange(3 * self.data.nt, x.size))
        return np.concatenate([base, ext], axis=-1)

    # --- the engine's protocol -------------------------------------------------------
    def residuals(self, X: np.ndarray) -> np.ndarray:
        """Whitened residuals ``(B, 2·n_freq·n²)``; ``½‖r‖² = Σ|Ĥ − H|²/σ²``.

        A parameter vector whose model cannot be evaluated (a singular matrix on the
        way) or overflows gets residuals of 1e150.
        """
        X = np.atleast_2d(X)
        try:
            with np.errstate(all="ignore"):
                Hm = self.forward(X)
        except (ValueError, np.linalg.LinAlgError):
            if X.shape[0] == 1:
                return np.full((1, 2 * self.data.H.size), _BAD)
            return np.concatenate([self.residuals(X[i : i + 1]) for i in range(X.shape[0])])
        e = Hm - self.data.H[None]
        e = self.whiten(e.reshape(*e.shape[:2], -1)[..., None])[..., 0]
        r = np.concatenate([e.real, e.imag], axis=-1).reshape(e.shape[0], -1)
        return np.where(np.isfinite(r), r, _BAD)

    def normal_equations(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``JᵀJ`` and ``Jᵀr`` of :meth:`residuals` at one set, line by line."""
        F = self.data.omega.size
        with np.errstate(all="ignore"):
            J = self.whiten(self.jacobian_H(x).reshape(F, self.data.n**2, -1))
            e = self.forward(x[None])[0] - self.data.H
        e = self.whiten(e.reshape(F, -1)[..., None])[..., 0]
        # Re Σ_k J_kᴴ J_k and Re Σ_k J_kᴴ e_k: real products per line (small, unthreaded).
        R = np.concatenate([J.real, J.imag], axis=1)  # (F, 2m, P)
        R = np.where(np.isfinite(R), R, 0.0)
        r = np.concatenate([e.real, e.imag], axis=1)[..., None]
        r = np.where(np.isfinite(r), r, 0.0)
        Rt = np.swapaxes(R, -1, -2)
        return np.matmul(Rt, R).sum(axis=0), np.matmul(Rt, r)[..., 0].sum(axis=0)


def fd_jacobian(effect: Effect, x: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Forward differences of ``H_obs`` in the columns ``cols``: ``(n_freq, n, n, k)``.

    Step ``FD_STEP·max(1, |x|)`` on the order-one scaled parameters (``√ε``-sized, so the
    truncation and round-off errors are both ~1e-8 relative).
    """
    h = FD_STEP * np.maximum(1.0, np.abs(x[cols]))
    X = np.repeat(x[None], cols.size + 1, axis=0)
    X[np.arange(1, cols.size + 1), cols] += h
    with np.errstate(all="ignore"):
        Hs = effect.forward(X)
        J = (Hs[1:] - Hs[0][None]) / h[:, None, None, None]
    return np.moveaxis(np.where(np.isfinite(J), J, 0.0), 0, -1)


def sumsq(effect: Effect, X: np.ndarray) -> np.ndarray:
    """``Σ|Ĥ − H|²/σ²`` of each parameter vector of ``X`` ``(B, P)``: shape ``(B,)``."""
    return 0.5 * np.sum(effect.residuals(X) ** 2, axis=1)


@dataclass(frozen=True, eq=False)
class Fit:
    """Least-squares optimum and its Laplace (Gauss–Newton) approximation.

    Attributes
    ----------
    x : ndarray, shape (P,)
        Optimum of the scaled parameters.
    cov : ndarray, shape (P, P)
        ``(JᵀJ/r² + I/PRIOR_SD²)⁻¹`` with ``J`` the Jacobian of the whitened residual.
    r2 : float
        Squared relative noise level (``1`` if the noise was given).
    sumsq : float
        ``Σ|Ĥ − H|²/σ²`` at the optimum.
    n_obs : int
        Number of real observations (twice the complex elements).
    success : bool
        The fit stopped on its tolerance and the posterior precision is positive
        definite.
    """

    x: np.ndarray
    cov: np.ndarray
    r2: float
    sumsq: float
    n_obs: int
    success: bool


def fit(effect: Effect, starts: list[np.ndarray], max_iter: int = MAX_ITER, screen: int = 8) -> Fit:
    """The engine's least squares from the best of several starts, and its Laplace step.

    With more than one start, each is first run for ``screen`` Levenberg–Marquardt
    iterations and only the best is carried to convergence.
    """
    finite = [x0 for x0 in starts if np.all(effect.residuals(x0[None]) < _BAD)]
    starts = finite or starts[:1]
    if len(starts) > 1:

        def fun(u):
            return effect.residuals(u[None])[0]

        # A trial step whose normal equations overflow (a start with an unstable pole,
        # e^{AT} of a truncated record) gives a non-finite cost, which the engine rejects.
        with np.errstate(over="ignore", invalid="ignore"):
            trial = [
                levenberg_marquardt(fun, effect.normal_equations, x0, screen, FTOL, XTOL)
                for x0 in starts
            ]
        starts = [min(trial, key=lambda t: float(t[1] @ t[1]))[0]]
    return refit(effect, effect.refine(starts[0]), max_iter)


def refit(effect: Effect, x0: np.ndarray, max_iter: int = MAX_ITER) -> Fit:
    """Least squares from ``x0`` alone (no screening, no refinement) and its Laplace step."""
    ones = np.ones(effect.n_params)
    with np.errstate(over="ignore", invalid="ignore"):  # overflowing trials: rejected (see fit)
        best = least_squares(effect, x0, ones, max_iter, FTOL, XTOL, ROUNDS)
    q = 0.5 * best.cost
    n_complex = effect.data.H.size
    P = best.theta.size
    r2 = 1.0 if effect.data.noise_known else level2(q, n_complex, P / 2.0)
    # Posterior precision: the Gauss–Newton Hessian JᵀJ/r² plus a unit-variance
    # Gaussian prior on the order-one scaled parameters (centred at the optimum, so it
    # leaves the fit alone), which keeps directions the data do not inform finite.
    prior = 1.0 / PRIOR_SD**2
    ok = best.converged and _pd(best.JtJ / r2 + prior * np.eye(P))
    cov = laplace_cov(best.JtJ, r2, prior)
    return Fit(x=best.theta, cov=cov, r2=r2, sumsq=q, n_obs=2 * n_complex, success=bool(ok))


def draw(fit_: Fit, rng: np.random.Generator, n_draws: int, noise_known: bool):
    """Laplace draws: parameters ``(D, P)`` and squared noise levels ``(D,)``."""
    q = None if noise_known else fit_.sumsq
    return laplace_draws(fit_.x, fit_.cov, rng, n_draws, q, fit_.n_obs)


def pointwise_loglik(effect: Effect, X: np.ndarray, r2: np.ndarray, chunk: int = 64) -> np.ndarray:
    """Complex-Gaussian log-likelihood of each line for each draw, shape ``(D, n_freq)``.

    ``log p(H_k | θ) = Σ_ij [−log(π σ²_kij) − |H_kij − Ĥ_kij(θ)|²/σ²_kij]`` with
    ``σ_kij = r/w_kij``.
    """
    data = effect.data
    noise = DiagonalNoise(1.0 / data.w)
    F = data.freqs.size
    out = np.empty((X.shape[0], F))
    for a in range(0, X.shape[0], chunk):
        sl = slice(a, a + chunk)
        q = 0.5 * np.sum(effect.residuals(X[sl]).reshape(-1, F, 2 * data.n**2) ** 2, axis=2)
        out[sl] = loglik(noise.log_norm, q, noise.n_el, 0.5 * np.log(r2[sl])[:, None])
    # A draw whose model overflows (an unstable trial) explains nothing: give it a
    # finite, very poor log-likelihood instead of NaN so that PSIS still runs.
    bad = ~np.isfinite(out)
    if bad.any():
        floor = np.min(out[~bad]) if (~bad).any() else -1e12
        out[bad] = floor - 1e6
    return out


def dsm_starts(effect: Effect, H_corr: np.ndarray, extra: np.ndarray, keep: int = 2) -> list[np.ndarray]:
    """Starts from the DSM fit of corrected data, for a grid of effect parameters.

    Parameters
    ----------
    effect : Effect
        The model whose full residual ranks the candidates.
    H_corr : ndarray, shape (G, n_freq, n, n)
        The data with the effect undone for each of ``G`` candidate parameter values.
    extra : ndarray, shape (G, n_extra)
        The candidate (scaled) effect parameters.
    keep : int
        Number of best candidates returned (by the residual of the full model).

    Returns
    -------
    list of ndarray, each ``(P,)``
        Base parameters from the viscous DSM regression of each corrected dataset
        (Eqs. 2–4 and 14, with the known window undone) joined to its effect
        parameters, best first.
    """
    from ..dsm import fit_arrays

    d = effect.data
    ok = np.all(np.isfinite(H_corr), axis=(1, 2, 3))
    ok &= np.linalg.cond(H_corr).max(axis=1) < 1e12
    H_corr, extra = H_corr[ok], extra[ok]
    if H_corr.shape[0] == 0:
        return []
    p = fit_arrays(inv(H_corr), d.omega, "viscous", None)
    M, K, C = unwindow(p["M"], p["K"], p["C"], float(d.s[0].real))
    xb = np.stack([base_x(M[g], K[g], C[g], d) for g in range(M.shape[0])])
    X = np.concatenate([xb, extra], axis=1)
    cost = sumsq(effect, X)
    idx = np.argsort(cost)[:keep]
    return [X[i] for i in idx]
