"""Core of the criticism models: data container, base viscous layout, fit, Laplace draws.

Every model is the viscous base ``S(s) = K + s²M + sC`` (``s = jω``, or ``s = σ + jω``
when a known exponential window of time constant ``1/σ`` was applied) plus the few
parameters of one effect. Parameters are scaled to order one: the base vector holds
the upper triangles of ``M/s_M``, ``K/s_K`` and ``C/s_C``; an effect appends its own.
Forward models take a batch of parameter vectors ``X`` of shape ``(B, P)`` and return
``H`` of shape ``(B, n_freq, n, n)``, so Jacobians and posterior draws are one call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .._linalg import inv

#: Forward-difference step on the order-one scaled parameters (≈ √ε).
FD_STEP = 1.5e-8
#: Prior standard deviation of every scaled parameter (see :func:`fit`).
PRIOR_SD = 1.0
#: Floor of the squared relative noise level when it is estimated (``noise=None``):
#: r = 1e-9, 180 dB below |H|, far under any measurement but above the round-off of a
#: synthesised or 15-digit exported H (1e-15 x cond). Without it, exact data give r ~ 1e-15
#: and every round-off difference between two models scores thousands of ELPD units.
R2_FLOOR = 1e-18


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
        Inverse noise scale of each element: ``1/|H|`` when the noise is unknown (the
        relative level ``r`` is then a parameter), else ``1/σ`` with ``r = 1`` fixed.
    noise_known : bool
    scales : dict
        ``"M"``, ``"K"``, ``"C"``: typical magnitudes used to scale the parameters.
    """

    H: np.ndarray
    freqs: np.ndarray
    omega: np.ndarray
    s: np.ndarray
    w: np.ndarray
    noise_known: bool
    scales: dict

    @property
    def n(self) -> int:
        """Number of dofs."""
        return self.H.shape[-1]

    @property
    def nt(self) -> int:
        """Number of entries of a symmetric ``n × n`` matrix's upper triangle."""
        return self.n * (self.n + 1) // 2


def sym(tri: np.ndarray, n: int) -> np.ndarray:
    """Symmetric matrices ``(..., n, n)`` from upper triangles ``(..., n(n+1)/2)``."""
    iu = np.triu_indices(n)
    out = np.zeros(tri.shape[:-1] + (n, n), dtype=tri.dtype)
    out[..., iu[0], iu[1]] = tri
    out[..., iu[1], iu[0]] = tri
    return out


def tri(A: np.ndarray) -> np.ndarray:
    """Upper triangle ``(..., n(n+1)/2)`` of the symmetric part of ``A`` ``(..., n, n)``."""
    n = A.shape[-1]
    iu = np.triu_indices(n)
    As = 0.5 * (A + np.swapaxes(A, -1, -2))
    return As[..., iu[0], iu[1]]


def base_mats(X: np.ndarray, data: Data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M, K, C`` of shape ``(B, n, n)`` from parameter vectors ``X`` ``(B, P)``."""
    nt, n, sc = data.nt, data.n, data.scales
    M = sym(X[:, :nt] * sc["M"], n)
    K = sym(X[:, nt : 2 * nt] * sc["K"], n)
    C = sym(X[:, 2 * nt : 3 * nt] * sc["C"], n)
    return M, K, C


def base_x(M: np.ndarray, K: np.ndarray, C: np.ndarray, data: Data) -> np.ndarray:
    """Scaled base parameter vector ``(3 n(n+1)/2,)`` of (symmetrised) ``M, K, C``."""
    sc = data.scales
    return np.concatenate([tri(M) / sc["M"], tri(K) / sc["K"], tri(C) / sc["C"]])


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
    """

    name = "none"
    nests: tuple[str, ...] = ()
    extra_names: tuple[str, ...] = ()

    def __init__(self, data: Data, location: tuple[int, ...] = ()) -> None:
        self.data = data
        self.location = tuple(int(i) for i in location)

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

    def forward(self, X: np.ndarray) -> np.ndarray:
        """Receptance ``(B, n_freq, n, n)`` of parameter vectors ``X`` ``(B, P)``."""
        M, K, C = base_mats(X, self.data)
        return inv(stiffness(M, K, C, self.data.s))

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


@dataclass(frozen=True, eq=False)
class Fit:
    """Least-squares optimum and its Laplace (Gauss–Newton) approximation.

    Attributes
    ----------
    x : ndarray, shape (P,)
        Optimum of the scaled parameters.
    cov : ndarray, shape (P, P)
        ``r²/2 (JᵀJ)⁻¹`` with ``J`` the Jacobian of the whitened residual.
    r2 : float
        Squared relative noise level (``1`` if the noise was given).
    sumsq : float
        ``‖e‖²`` of the whitened residual at the optimum.
    n_obs : int
        Number of real observations (twice the complex elements).
    success : bool
    """

    x: np.ndarray
    cov: np.ndarray
    r2: float
    sumsq: float
    n_obs: int
    success: bool


def _resid(effect: Effect, X: np.ndarray) -> np.ndarray:
    """Whitened residuals ``(B, 2N)`` (real parts then imaginary parts).

    A parameter vector whose model cannot be evaluated (a singular matrix on the way)
    gets residuals of 1e150.
    """
    try:
        Hm = effect.forward(X)
    except (ValueError, np.linalg.LinAlgError):
        if X.shape[0] == 1:
            return np.full((1, 2 * effect.data.H.size), 1e150)
        return np.concatenate([_resid(effect, X[i : i + 1]) for i in range(X.shape[0])])
    z = (Hm - effect.data.H[None]) * effect.data.w[None]
    z = z.reshape(z.shape[0], -1)
    return np.concatenate([z.real, z.imag], axis=1)


def _finite(e: np.ndarray) -> np.ndarray:
    """Residuals with non-finite values (a wild trial step) replaced by a large value."""
    return np.where(np.isfinite(e), e, 1e150)


def jacobian(effect: Effect, x: np.ndarray, r0: np.ndarray | None = None) -> np.ndarray:
    """Forward-difference Jacobian ``(2N, P)`` of the whitened residual, one batched call.

    Step ``FD_STEP·max(1, |x|)`` on the order-one scaled parameters (``√ε``-sized, so the
    truncation and round-off errors are both ~1e-8 relative).
    """
    h = FD_STEP * np.maximum(1.0, np.abs(x))
    X = np.concatenate([x[None], x + np.diag(h)]) if r0 is None else x + np.diag(h)
    with np.errstate(all="ignore"):
        R = _resid(effect, X)
        if r0 is None:
            r0, R = R[0], R[1:]
        J = ((R - r0[None]) / h[:, None]).T
    return np.where(np.isfinite(J), J, 0.0)


def sumsq(effect: Effect, X: np.ndarray) -> np.ndarray:
    """``‖e‖²`` of each parameter vector of ``X`` ``(B, P)``: shape ``(B,)``."""
    return np.sum(_resid(effect, X) ** 2, axis=1)


def fit(effect: Effect, starts: list[np.ndarray], max_nfev: int = 100, screen: int = 8) -> Fit:
    """Least squares (Levenberg–Marquardt) from the best of several starts.

    With more than one start, each is first run for ``screen`` evaluations and only the
    best is carried to convergence. The Laplace covariance uses the Gauss–Newton
    Hessian at the optimum (see below).
    """
    finite = [x0 for x0 in starts if np.all(np.isfinite(_resid(effect, x0[None])))]
    starts = finite or starts[:1]

    def run(x0: np.ndarray, nfev: int):
        with np.errstate(all="ignore"):
            return least_squares(
                lambda x: _finite(_resid(effect, x[None])[0]),
                x0,
                jac=lambda x: jacobian(effect, x),
                method="lm",
                xtol=1e-9,
                ftol=1e-9,
                max_nfev=nfev,
            )

    if len(starts) > 1:
        trial = [run(x0, screen) for x0 in starts]
        starts = [min(trial, key=lambda r: r.cost).x]
    best = run(effect.refine(starts[0]), max_nfev)
    x = best.x
    J = jacobian(effect, x)
    e2 = float(2.0 * best.cost)
    n_obs = J.shape[0]
    P = x.size
    if effect.data.noise_known:
        r2 = 1.0
    else:
        r2 = max(e2 / max(n_obs / 2.0 - P / 2.0, 1.0), R2_FLOOR)
    # Posterior precision: the Gauss–Newton Hessian 2JᵀJ/r² plus a unit-variance
    # Gaussian prior on the order-one scaled parameters (centred at the optimum, so it
    # leaves the fit alone), which keeps directions the data do not inform finite.
    prec = 2.0 * (J.T @ J) / r2 + np.eye(P) / PRIOR_SD**2
    lam, V = np.linalg.eigh(0.5 * (prec + prec.T))
    cov = (V / lam) @ V.T
    return Fit(x=x, cov=0.5 * (cov + cov.T), r2=r2, sumsq=e2, n_obs=n_obs, success=bool(best.success))


def draw(fit_: Fit, rng: np.random.Generator, n_draws: int, noise_known: bool):
    """Laplace draws: parameters ``(D, P)`` and squared noise levels ``(D,)``.

    ``x ~ N(x̂, cov)``; for unknown noise ``r² = 2‖e‖²/χ²_ν`` with ``ν = n_obs − P`` (the
    posterior of a Gaussian variance under a flat prior on ``log r``), floored at
    ``R2_FLOOR``.
    """
    lam, V = np.linalg.eigh(fit_.cov)
    A = V * np.sqrt(np.clip(lam, 0.0, None))
    X = fit_.x + rng.standard_normal((n_draws, fit_.x.size)) @ A.T
    if noise_known:
        r2 = np.ones(n_draws)
    else:
        nu = max(fit_.n_obs - fit_.x.size, 1)
        r2 = np.maximum(2.0 * fit_.sumsq / rng.chisquare(nu, n_draws), R2_FLOOR)
    return X, r2


def pointwise_loglik(effect: Effect, X: np.ndarray, r2: np.ndarray, chunk: int = 64) -> np.ndarray:
    """Complex-Gaussian log-likelihood of each line for each draw, shape ``(D, n_freq)``.

    ``log p(H_k | θ) = Σ_ij [−log(π σ²_kij) − |H_kij − Ĥ_kij(θ)|²/σ²_kij]`` with
    ``σ_kij = r/w_kij``.
    """
    data = effect.data
    const = np.sum(2.0 * np.log(data.w) - np.log(np.pi), axis=(1, 2))  # (F,)
    nel = data.n * data.n
    out = np.empty((X.shape[0], data.freqs.size))
    for a in range(0, X.shape[0], chunk):
        sl = slice(a, a + chunk)
        with np.errstate(all="ignore"):
            e = _resid(effect, X[sl])
            half = e.shape[1] // 2  # real parts, then imaginary parts, line-major
            q = np.sum(
                (e[:, :half] ** 2 + e[:, half:] ** 2).reshape(e.shape[0], data.freqs.size, -1), axis=2
            )
        out[sl] = const[None] - nel * np.log(r2[sl])[:, None] - q / r2[sl][:, None]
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
    sig = float(d.s[0].real)
    M = p["M"]
    C = p["C"] - 2 * sig * M
    K = p["K"] - sig * C - sig**2 * M
    xb = np.stack([base_x(M[g], K[g], C[g], d) for g in range(M.shape[0])])
    X = np.concatenate([xb, extra], axis=1)
    cost = sumsq(effect, X)
    idx = np.argsort(cost)[:keep]
    return [X[i] for i in idx]
