"""A proper, weakly informative prior for :func:`bayesdsm.identify`.

:class:`Prior` puts an independent Wishart distribution on every sampled matrix (``M``,
``K`` and the damping blocks ``C``, ``D`` of :mod:`bayesdsm.model.damping`), centred on
reference matrices of the user's physical scales, and a log-normal distribution on the
noise scale ``s`` where it is sampled. :func:`posterior_mode` moves the likelihood's
mode (the sampler's start and whitening) to the posterior mode under that prior, and
:func:`log_posterior` is what the sampler then draws from, so that the Laplace
approximation and the emcee posterior are of the same density.

With ``prior=None`` :func:`bayesdsm.identify` keeps its flat prior (uniform on every
element, ``M`` positive definite, ``L(ω)`` positive semidefinite on the band): not
proper, so that simulation-based calibration (drawing the truth from the prior) is not
possible with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import multigammaln

from ..model.fit import levenberg_marquardt, rewhitened, sqrt_cov_scaled
from ..model.layout import Layout

__all__ = ["Prior", "check_prior", "posterior_mode", "log_posterior"]

#: Matrix blocks a :class:`Prior` can hold (the polynomial model's ``L_coef`` has none:
#: its coefficient matrices are not positive semidefinite one by one).
PRIOR_BLOCKS = ("M", "K", "C", "D")
_ROUNDS = 6  # largest number of (matrices, log s) alternations of posterior_mode
_LOG_S_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class Prior:
    """Independent Wishart priors on the matrices and a log-normal prior on the noise scale.

    Every matrix ``X`` of the model (``M``, ``K``, and the damping blocks: ``C`` for
    ``"viscous"``, ``D`` for ``"structural"``, both for ``"viscous+structural"``) has
    the density of a Wishart distribution with ``ν = dof`` degrees of freedom and mean
    the reference matrix ``X₀``::

        X ~ W_n(ν, X₀/ν),   log p(X) = ½(ν − n − 1) log det X − ½ν tr(X₀⁻¹ X) + const,

    with respect to Lebesgue measure on the upper-triangle elements (the parameters of
    :class:`bayesdsm.model.layout.Layout`), as :func:`scipy.stats.wishart`. Where the
    noise scale ``s`` is sampled (``identify(FRFEstimate)``: the scale of the estimate's
    covariance; ``noise="relative"``: the relative level), ``log s ~ N(log
    noise_median, noise_log_sd²)``. The parameters of the error models
    ``"absolute"``, ``"smooth"`` and ``"mixture"`` keep their uniform prior on a bounded
    box (:mod:`bayesdsm.model.error_models`), which is proper already.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        Reference mass matrix (kg), symmetric positive definite: the prior mean of ``M``.
    K : ndarray, shape (n, n)
        Reference stiffness matrix (N/m), symmetric positive definite. The Wishart has
        no mass on singular matrices, so a free–free structure (rigid-body modes, ``K``
        singular) is outside this prior's support.
    C : ndarray, shape (n, n), optional
        Reference viscous damping matrix (N s/m), symmetric positive definite; needed
        for ``model="viscous"`` and ``"viscous+structural"``.
    D : ndarray, shape (n, n), optional
        Reference structural damping matrix (N/m), symmetric positive definite; needed
        for ``model="structural"`` and ``"viscous+structural"``.
    dof : float, optional
        Degrees of freedom ``ν >= n + 1`` (``None``: ``n + 3``). The coefficient of
        variation of a diagonal element is ``√(2/ν)``: 0.63 for ``ν = 5``, 0.26 for
        ``ν = 30``.
    noise_median : float
        Median of ``s`` (dimensionless; 1 means the estimate's covariance is right).
    noise_log_sd : float
        Standard deviation of ``log s``.

    Notes
    -----
    **Why weakly informative.** The support is exactly the physically admissible set
    (``M``, ``K`` positive definite, damping positive semidefinite: passivity), and the
    density sits on the user's physical scales (the reference matrices: a nominal model,
    a DSM estimate) with a spread of order one in log scale: with ``ν = n + 3`` a
    diagonal element varies by ``√(2/ν)`` (0.58 for ``n = 3``), the eigenvalues (the
    squared natural frequencies, the modal damping) by factors of several, and the
    matrices' orientation (the mode shapes) is free. A measured FRF pins the matrices
    to about a percent, so the data dominate wherever they inform; the prior bounds
    what they do not inform (a mode outside the band, an unobservable damping term) and
    makes the posterior proper, so that it can be calibrated by simulation-based
    calibration (draw the truth from the prior, simulate, identify, rank).
    For ``ν >= n + 1`` the density is bounded, and for ``ν > n + 1`` its mode
    ``(ν − n − 1)X₀/ν`` is interior.
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray | None = None
    D: np.ndarray | None = None
    dof: float | None = None
    noise_median: float = 1.0
    noise_log_sd: float = 2.0

    def __post_init__(self) -> None:
        n = None
        for name in PRIOR_BLOCKS:
            X = getattr(self, name)
            if X is None:
                if name in ("M", "K"):
                    raise ValueError(f"Prior: {name} is required (a reference matrix)")
                continue
            X = np.array(X, dtype=float)
            if X.ndim != 2 or X.shape[0] != X.shape[1] or X.shape[0] == 0:
                raise ValueError(f"Prior: {name} must be a square matrix; received shape {X.shape}")
            if n is not None and X.shape[0] != n:
                raise ValueError(f"Prior: {name} is {X.shape[0]}×{X.shape[0]}, M is {n}×{n}")
            n = X.shape[0]
            if not np.all(np.isfinite(X)) or not np.allclose(X, X.T, rtol=1e-10, atol=0.0):
                raise ValueError(f"Prior: {name} must be finite and symmetric")
            try:
                np.linalg.cholesky(X)
            except np.linalg.LinAlgError:
                raise ValueError(f"Prior: {name} must be positive definite") from None
            X = 0.5 * (X + X.T)
            X.setflags(write=False)
            object.__setattr__(self, name, X)
        dof = float(n + 3) if self.dof is None else self.dof
        try:
            dof = float(dof)
        except (TypeError, ValueError):
            raise ValueError(
                f"Prior: dof must be a float >= n + 1 = {n + 1}; received {self.dof!r}"
            ) from None
        if not (np.isfinite(dof) and dof >= n + 1):
            raise ValueError(f"Prior: dof must be finite and >= n + 1 = {n + 1}; received {dof}")
        object.__setattr__(self, "dof", dof)
        for name in ("noise_median", "noise_log_sd"):
            val = getattr(self, name)
            try:
                val = float(val)
            except (TypeError, ValueError):
                raise ValueError(f"Prior: {name} must be a float > 0; received {val!r}") from None
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"Prior: {name} must be finite and > 0; received {val}")
            object.__setattr__(self, name, val)

    @property
    def n(self) -> int:
        """Matrix size (number of dofs)."""
        return int(self.M.shape[0])

    def matrices(self) -> dict[str, np.ndarray]:
        """The reference matrices given, by block name."""
        return {k: getattr(self, k) for k in PRIOR_BLOCKS if getattr(self, k) is not None}

    # --- densities ------------------------------------------------------------------
    def logpdf_matrix(self, name: str, X: np.ndarray) -> np.ndarray:
        """Wishart log density of matrices ``X`` ``(..., n, n)`` of block ``name``: ``(...)``.

        ``-inf`` where ``X`` is not positive definite. Equal to
        ``scipy.stats.wishart(df=dof, scale=X₀/dof).logpdf`` (tested).
        """
        X0 = getattr(self, name)
        n, nu = self.n, self.dof
        X = np.asarray(X, dtype=float)
        sign, logdet = np.linalg.slogdet(X)
        pd = _positive_definite(X)
        B = np.linalg.inv(X0) * nu
        tr = np.einsum("ij,...ji->...", B, X)
        _, logdet0 = np.linalg.slogdet(X0 / nu)
        log_z = 0.5 * nu * n * np.log(2.0) + 0.5 * nu * logdet0 + multigammaln(0.5 * nu, n)
        with np.errstate(invalid="ignore"):
            lp = 0.5 * (nu - n - 1) * np.where(pd, logdet, 0.0) - 0.5 * tr - log_z
        return np.where(pd & (sign > 0), lp, -np.inf)

    def logpdf_log_scale(self, log_s: np.ndarray) -> np.ndarray:
        """Normal log density of ``log s`` (mean ``log noise_median``, sd ``noise_log_sd``)."""
        z = (np.asarray(log_s, dtype=float) - np.log(self.noise_median)) / self.noise_log_sd
        return -0.5 * z**2 - np.log(self.noise_log_sd) - 0.5 * np.log(2.0 * np.pi)

    def logpdf(self, theta: np.ndarray, layout: Layout) -> np.ndarray:
        """Log prior density of parameter vectors ``θ`` ``(..., ≥ n_par)``: ``(...)``.

        The matrix blocks of ``layout`` and, where it samples it, ``log s``; entries
        beyond ``layout.n_par`` (an error model's ``η``, uniform on its box) add a
        constant and are ignored.
        """
        theta = np.asarray(theta, dtype=float)
        mats = layout.unpack(theta[..., : layout.n_par])
        out = np.zeros(theta.shape[:-1])
        for name, _ in layout.blocks:
            out = out + self.logpdf_matrix(name, mats[name])
        if layout.log_scale:
            out = out + self.logpdf_log_scale(mats["log_scale"])
        return out

    def grad_hess(self, theta: np.ndarray, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
        """Gradient ``(P,)`` and Hessian ``(P, P)`` of the matrices' log prior at one ``θ``.

        ``P = layout.n_par − [log s]``: the matrix blocks' upper-triangle elements. With
        ``G = ½(ν − n − 1)X⁻¹ − ½ν X₀⁻¹`` the gradient of element ``(i, j)`` is ``G_ij``
        (``2G_ij`` off the diagonal), and the Hessian ``−½(ν − n − 1) tr(X⁻¹E_p X⁻¹E_q)``
        with ``E_p`` the symmetric unit matrix of element ``p``.
        """
        n, nu = self.n, self.dof
        iu = np.triu_indices(n)
        T = iu[0].size
        E = np.zeros((T, n, n))
        E[np.arange(T), iu[0], iu[1]] = 1.0
        E[np.arange(T), iu[1], iu[0]] = 1.0
        mats = layout.unpack(np.asarray(theta, dtype=float)[: layout.n_par])
        g, h = [], []
        for name, _ in layout.blocks:
            Xi = np.linalg.inv(mats[name])
            G = 0.5 * (nu - n - 1) * Xi - 0.5 * nu * np.linalg.inv(getattr(self, name))
            g.append(np.einsum("ij,pji->p", G, E))
            A = np.matmul(Xi[None], E)  # (T, n, n)
            h.append(-0.5 * (nu - n - 1) * np.einsum("pij,qji->pq", A, A))
        P = T * len(layout.blocks)
        H = np.zeros((P, P))
        for b, hb in enumerate(h):
            H[b * T : (b + 1) * T, b * T : (b + 1) * T] = hb
        return np.concatenate(g), H

    def log_max(self, layout: Layout) -> float:
        """Supremum of the matrices' log prior (at the Wishart mode, or ``X → 0`` for ``ν = n + 1``)."""
        n, nu = self.n, self.dof
        out = 0.0
        for name, _ in layout.blocks:
            X0 = getattr(self, name)
            if nu > n + 1:
                out += float(self.logpdf_matrix(name, (nu - n - 1) / nu * X0))
            else:  # the log det term vanishes; the trace term's sup is 0
                _, logdet0 = np.linalg.slogdet(X0 / nu)
                out -= 0.5 * nu * n * np.log(2.0) + 0.5 * nu * logdet0 + multigammaln(0.5 * nu, n)
        return out

    # --- draws ----------------------------------------------------------------------
    def sample(self, seed: object = None) -> dict[str, np.ndarray]:
        """One draw of every reference matrix's block, and ``"noise_scale"`` ``s``.

        ``seed``: an int or a ``numpy.random.Generator``. Returns matrices ``(n, n)``
        keyed by block name and ``s`` (float).
        """
        from scipy.stats import wishart

        gen = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        out: dict = {}
        for name, X0 in self.matrices().items():
            X = wishart(df=self.dof, scale=X0 / self.dof).rvs(random_state=gen)
            out[name] = 0.5 * (X + X.T)
        out["noise_scale"] = float(self.noise_median * np.exp(self.noise_log_sd * gen.standard_normal()))
        return out


def _positive_definite(X: np.ndarray) -> np.ndarray:
    """Whether each matrix of ``X`` ``(..., n, n)`` is finite and positive definite: ``(...)``."""
    finite = np.all(np.isfinite(X), axis=(-2, -1))
    lam = np.linalg.eigvalsh(np.where(finite[..., None, None], X, 0.0))[..., 0]
    return finite & (lam > 0)


def check_prior(prior: object, layout: Layout, likelihood: str) -> Prior | None:
    """``prior`` validated against the model (``ValueError``/``TypeError`` naming ``prior``)."""
    if prior is None:
        return None
    if not isinstance(prior, Prior):
        raise TypeError(f"prior must be a bayesdsm.Prior or None; received {type(prior).__name__}")
    if likelihood != "frf":
        raise ValueError(f"prior needs likelihood='frf'; received likelihood={likelihood!r}")
    if prior.n != layout.n:
        raise ValueError(f"prior's matrices are {prior.n}×{prior.n}; H has {layout.n} dofs")
    for name, _ in layout.blocks:
        if name not in PRIOR_BLOCKS:
            raise ValueError(
                f"prior has no distribution for {name!r} (the polynomial model); use prior=None"
            )
        if getattr(prior, name) is None:
            raise ValueError(f"prior has no reference {name} matrix, which this damping model needs")
    return prior


def log_posterior(lik, prior: Prior):
    """``θ ↦ lik(θ) + prior.logpdf(θ)``: the sampler's log density ``(W, d) -> (W,)``."""
    layout = lik.layout

    def logp(theta: np.ndarray) -> np.ndarray:
        theta = np.atleast_2d(theta)
        ll = np.asarray(lik(theta), dtype=float)
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(ll), ll + prior.logpdf(theta, layout), -np.inf)

    return logp


def posterior_mode(lik, prior: Prior, theta_hat: np.ndarray, root: np.ndarray):
    """The posterior mode under ``prior`` and its Laplace covariance root, from the likelihood's.

    The matrices: Levenberg–Marquardt (:func:`bayesdsm.model.fit.levenberg_marquardt`,
    then re-whitened) on ``‖r‖²/s² − 2 log p(X)`` with the likelihood's Gauss–Newton
    normal matrix and the prior's exact gradient and Hessian
    (:meth:`Prior.grad_hess`); ``−2 log p`` enters the residual vector as one entry
    ``√(2(log p_max − log p))``. ``log s`` (where sampled): the exact maximiser of its
    conditional (concave, Newton). The two alternate until ``log s`` moves by less than
    1e-6. Laplace covariance: ``(JᵀJ/s² − ∇²log p)⁻¹`` for the matrices, ``−1/∂²`` for
    ``log s``, no cross terms (as :func:`bayesdsm.posterior.laplace.frf_mode`); entries
    beyond the layout (an error model's ``η``, held at their mode) keep their rows of
    ``root``.

    Parameters
    ----------
    lik : FRFLikelihood or EstimateLikelihood
        ``residuals``, ``normal_equations``, ``layout``, ``misfit0``, ``n_obs``.
    prior : Prior
        The prior (its matrix blocks those of ``lik.layout``).
    theta_hat : ndarray, shape (d,)
        The likelihood's mode (the start).
    root : ndarray, shape (d, d)
        Its Laplace covariance root.

    Returns
    -------
    theta : ndarray, shape (d,)
    root : ndarray, shape (d, d)
    """
    layout = lik.layout
    P = layout.n_par - int(layout.log_scale)
    theta = np.array(theta_hat, dtype=float)
    if not np.isfinite(prior.logpdf(theta, layout)):
        # a start on the support's boundary (a projected PSD damping): move it inside
        ref = layout.pack(prior.matrices())[:P]
        theta[:P] = 0.99 * theta[:P] + 0.01 * ref
    scale = layout.block_scale(theta)[:P]
    c = prior.log_max(layout) + 1.0
    Q0 = float(np.sum(lik.misfit0))

    def full(u: np.ndarray) -> np.ndarray:
        t = theta.copy()
        t[:P] = u * scale
        return t

    log_s = float(theta[P]) if layout.log_scale else 0.0
    A = np.zeros((P, P))
    for _ in range(_ROUNDS):
        s2 = np.exp(2.0 * log_s)

        def fun(u, s2=s2):
            t = full(u)
            lp = float(prior.logpdf(t, layout))
            r = lik.residuals(t)[0] / np.sqrt(s2)
            return np.append(r, np.sqrt(2.0 * max(c - lp, 0.0)) if np.isfinite(lp) else np.inf)

        def normal(u, s2=s2):
            t = full(u)
            JtJ, Jtr = lik.normal_equations(t)
            g, H = prior.grad_hess(t, layout)
            return (JtJ / s2 - H) * np.outer(scale, scale), (Jtr / s2 - g) * scale

        u, r, A, _ = levenberg_marquardt(fun, normal, theta[:P] / scale)
        u, r, A, _ = rewhitened(fun, normal, u, r, A, True)
        theta = full(u)
        if not layout.log_scale:
            break
        Q = 0.5 * float(np.sum(lik.residuals(theta)[0] ** 2)) + Q0
        new = _log_s_mode(Q, lik.n_obs, prior, log_s)
        theta[P] = new
        done = abs(new - log_s) < _LOG_S_TOL
        log_s = new
        if done:
            break
    cov_u = np.linalg.inv(0.5 * (A + A.T))
    cov = root @ root.T
    cov[:P, :] = 0.0
    cov[:, :P] = 0.0
    cov[:P, :P] = cov_u * np.outer(scale, scale)
    if layout.log_scale:
        Q = 0.5 * float(np.sum(lik.residuals(theta)[0] ** 2)) + Q0
        cov[P, :] = 0.0
        cov[:, P] = 0.0
        cov[P, P] = 1.0 / (4.0 * Q * np.exp(-2.0 * log_s) + prior.noise_log_sd**-2)
    return theta, sqrt_cov_scaled(cov, np.sqrt(np.diag(cov)))


def _log_s_mode(Q: float, N: int, prior: Prior, start: float) -> float:
    """Maximiser of ``−Q e^{−2ℓ} − 2Nℓ + log N(ℓ; log median, sd²)`` (concave) by Newton."""
    mu, tau2 = np.log(prior.noise_median), prior.noise_log_sd**2
    ell = 0.5 * np.log(max(Q, 1e-300) / N) if np.isfinite(start) else start
    for _ in range(100):
        e = Q * np.exp(-2.0 * ell)
        g = 2.0 * e - 2.0 * N - (ell - mu) / tau2
        h = -4.0 * e - 1.0 / tau2
        step = -g / h
        ell += step
        if abs(step) < 1e-12:
            break
    return float(ell)
