"""The ``"leakage"`` error model of ``identify(noise=None)``: rows correlated by leakage.

An H1 estimate from a MIMO random test with uncorrelated forces of equal spectra has
the error covariance ``E[δH_oj conj(δH_pl)] = G_vv,op [G_xx⁻¹]_jl / d ∝ Σ_op(f) δ_jl``:
independent between inputs, but correlated between outputs through the residual
spectrum ``G_vv``. Its two parts: the sensors' noise (independent per output, smooth in
frequency) and the leaked transient of each record, one structural response seen by
every sensor (Schoukens, Pintelon & Rolain: proportional to the FRF's slope), so near a
resonance the rows' errors correlate by 0.8–0.98. Given ``H`` alone this model is, per
line ``f`` (``n × n``, outputs)::

    Σ(f) = diag(σ_i(f)²) + R D(f) D(f)ᴴ R / n,   D = Δf ∂H/∂f,  R = diag(r_i)

with ``σ_i`` the smooth level of :class:`~bayesdsm.model.error_models.Smooth` and ``D``
the data's complex slope along the lines (``Δf`` the finest line spacing). Its
diagonal is :class:`~bayesdsm.model.error_models.Row`'s, with the same ``η = (b, log
r)``: the correlation between rows is what this adds. The error of every column
``e_j`` of a line is ``CN(0, s² Σ(f))``.

``η`` is fitted by maximum likelihood at the matrices' fit and then held (a plug-in,
as ``"local"``); the covariance's scale ``s`` is sampled (flat prior on ``log s``), as
for an :class:`~bayesdsm.testsim.FRFEstimate`
(:class:`~bayesdsm.posterior.estimate_likelihood.EstimateLikelihood` is the
likelihood). Measured on the realistic suite's random tests (see
:mod:`bayesdsm.model.error_models`, ``"row"``): with the diagonal H1 std alone the
posterior lost to the DSM regression on two of six datasets that the estimate's full
covariance won by 7–14×.

Measured with this model in the choice (all 120 datasets of
``studies/realistic_suite.py``, Laplace at the mode, 2026-12-21): chosen on 112;
random tests' median ``max|Ĉ − C|`` 0.104 → 0.035 N s/m (DSM 0.215), their coverage
0.725 → 0.846; burst and impact unchanged (0.0055 and 0.0042; coverage 0.892 → 0.883
and 0.537 → 0.542); worse than the DSM on 2 datasets instead of 13 (a random test at
1.004× the DSM, and an impact test the model check fails). In the choice ``η`` counts
as 13 noise parameters (3-dof) although it is fitted, not sampled: its LOO optimism is
of that order, against ELPD differences of thousands on these data.
"""

from __future__ import annotations

import numpy as np

from ..model.error_models import Row, Smooth, fit_eta
from ..model.layout import Layout
from .estimate_likelihood import EstimateLikelihood

__all__ = ["row_covariance", "fit_row_covariance", "leakage_mode"]

_ALTERNATE = 4  # largest number of (matrices, η) alternations
_ETA_TOL = 1e-2  # their stopping change of η (log units)


def row_covariance(model: Row, D: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """``Σ(f)`` of every line: (n_freq, n, n), Hermitian positive definite.

    ``model``: the :class:`Row` error model (its smooth level and box); ``D``: the
    slopes ``Δf ∂H/∂f`` (n_freq, n, n); ``eta``: ``(b, log r)``.
    """
    n = model.n
    lv = Smooth.log_var(model, eta[:-n])[..., 0]  # (F, n): the smooth log σ_i²
    RD = np.exp(eta[-n:])[None, :, None] * D
    S = np.einsum("fij,fkj->fik", RD, np.conj(RD)) / n
    S[:, np.arange(n), np.arange(n)] += np.exp(lv)
    return S


def fit_row_covariance(model: Row, D: np.ndarray, E: np.ndarray, eta0: np.ndarray) -> np.ndarray:
    """Maximum-likelihood ``η`` of ``Σ(f)`` given residuals ``E`` (n_freq, n, n).

    Minimises ``Σ_f [n log det Σ(f) + tr(Σ(f)⁻¹ E Eᴴ)]`` inside the box of ``model``
    (L-BFGS-B, analytic gradient) from ``eta0``.
    """
    from scipy.optimize import minimize

    n = model.n
    S = np.einsum("fij,fkj->fik", E, np.conj(E))

    P = model.P  # (F, p) Legendre basis of the smooth level

    def obj(eta):
        Sig = row_covariance(model, D, eta)
        L = np.linalg.cholesky(Sig)
        logdet = 2.0 * np.sum(np.log(np.abs(np.einsum("fii->fi", L))))
        inv = np.linalg.inv(Sig)
        tr = np.real(np.einsum("fij,fji->", inv, S))
        # d/dη of n log det Σ + tr(Σ⁻¹S) is tr(G dΣ/dη), G = nΣ⁻¹ − Σ⁻¹SΣ⁻¹
        G = n * inv - inv @ S @ inv
        s2 = np.exp(Smooth.log_var(model, eta[:-n])[..., 0])  # (F, n)
        g_b = 2.0 * np.einsum("fi,fp->ip", np.real(np.einsum("fii->fi", G)) * s2, P)
        rel = Sig.copy()
        rel[:, np.arange(n), np.arange(n)] -= s2
        g_r = 2.0 * np.real(np.einsum("fij,fji->i", G, rel))
        F = S.shape[0]
        return (n * logdet + tr) / F, np.append(g_b.ravel(), g_r) / F

    x0 = np.clip(eta0, model.lo, model.hi)
    res = minimize(
        obj, x0, jac=True, method="L-BFGS-B", bounds=list(zip(model.lo, model.hi, strict=True))
    )
    return np.clip(res.x, model.lo, model.hi)


def _full(Sig: np.ndarray) -> np.ndarray:
    """``Σ_op δ_jl`` as (n_freq, n_out, n_in, n_out, n_in)."""
    return np.einsum("fop,jl->fojpl", Sig, np.eye(Sig.shape[-1]))


def leakage_mode(H, f, w, layout: Layout, dm, theta0: np.ndarray, decay: float = 0.0):
    """The ``"leakage"`` candidate: the matrices' mode under ``s² Σ(f; η̂)`` and its root.

    ``layout``: the matrices only; ``theta0``: their start (the relative model's mode).
    Alternates the fit of the matrices (with a sampled scale ``s``) with the
    maximum-likelihood ``η`` of :func:`fit_row_covariance` given the residuals, from the
    :class:`Row` model's ``η``, until ``η`` moves less than 1e-2 (at most 4 times).

    Returns
    -------
    Candidate
        ``error`` None; ``check_sigma``: ``√diag Σ`` of every element at ``η̂``
        (n_freq, n, n), the std the model check reads (times the sampled ``s``).
    """
    from ..model.forward import FRFModel
    from .noise_choice import Candidate, frf_fit

    model = Row(np.abs(H), f, H=H)
    D = np.gradient(H, np.asarray(f, dtype=float), axis=0) * np.min(np.diff(f))
    full = Layout(layout.n, layout.blocks, True)
    mats = layout.unpack(np.asarray(theta0, dtype=float))
    E = H - FRFModel(layout, w, decay).receptance(layout.unpack(np.asarray(theta0)[None]), full=True)[0]
    eta = fit_eta(model, np.abs(E) ** 2)
    psd = dm.psd_lines(w)
    for _ in range(_ALTERNATE):
        eta_new = fit_row_covariance(model, D, E, eta)
        moved = float(np.max(np.abs(eta_new - eta)))
        eta = eta_new
        lik = EstimateLikelihood(H, w, _full(row_covariance(model, D, eta)), full, psd, decay=decay)
        theta, root = frf_fit(lik, full, dm, w, [mats])
        mats = {k: v for k, v in full.unpack(theta).items() if k != "log_scale"}
        E = (
            H
            - FRFModel(layout, w, decay).receptance({k: v[None] for k, v in mats.items()}, full=True)[0]
        )
        if moved < _ETA_TOL:
            break
    Sig = row_covariance(model, D, eta)
    sd = np.sqrt(np.real(np.einsum("fii->fi", Sig)))  # (F, n): per output row
    cand = Candidate("leakage", lik, theta, root, None, model.k + 1)
    cand.check_sigma = np.broadcast_to(sd[:, :, None], H.shape).copy()
    return cand
