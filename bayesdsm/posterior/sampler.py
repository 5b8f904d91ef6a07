"""emcee runner: independent ensembles from dispersed starts, adaptive run length.

Each of ``n_ensembles`` ensembles is an ``emcee.EnsembleSampler`` (vectorised
log-probability; half independence Metropolis–Hastings from N(0, I), half
differential-evolution or random-walk moves) sampling whitened coordinates ``z`` with
``θ = θ̂ + L z``. The walkers of one ensemble are not independent, so each ensemble,
after burn-in and thinning, is pooled into ONE chain (walker after walker). Rank-
normalised R-hat and bulk ESS are computed across these independent chains. The run is
extended in chunks until every parameter has R-hat ≤ 1.01 and ESS ≥ ``min_ess`` and
the run is at least 12 autocorrelation times long, or ``max_steps`` is reached.

Failures raise :class:`bayesdsm.SamplerError` (a ``RuntimeError``) saying what happened
and what to do, never an exception of emcee's: a non-finite start or whitening, and
walkers running off to infinity (no start inside the prior's support is a
``ValueError``: the data then exclude a passive damping). The last is
an *improper posterior*: with flat priors on K, M and the damping, the data may not
bound some direction of the parameters (a dof set fitted above its limiting frequency
lets a mode of the model move out of the band), and the affine-invariant moves, whose
steps scale with the ensemble's spread, then carry the walkers away geometrically until
a coordinate overflows (emcee's "At least one parameter value was infinite"). The
log-posterior is ``-inf`` beyond ``Z_MAX`` Laplace standard deviations from the mode
(no walker can overflow), and a walker found beyond ``Z_RUNAWAY`` after a chunk stops
the run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import _validate as v
from ..errors import SamplerError

__all__ = [
    "Run",
    "SAMPLER_DEFAULTS",
    "sampler_options",
    "run_ensembles",
    "RHAT_MAX",
    "Z_MAX",
    "Z_RUNAWAY",
]

RHAT_MAX = 1.01
SAMPLER_DEFAULTS = {
    "n_walkers": None,
    "n_ensembles": 4,
    "max_steps": 20000,
    "min_ess": 400,
    "max_draws": 1000,
}
_DISPERSION = 1.5  # initial walkers: z ~ N(0, 1.5² I), over-dispersed w.r.t. Laplace
_FIRST_CHUNK = 30
_MIN_TAUS = 12
#: Support of the sampled log-posterior, in Laplace standard deviations from the mode
#: (whitened ``max |z|``): beyond it the log-posterior is ``-inf``, so that no walker
#: can overflow.
Z_MAX = 1e13
#: A walker farther than this (whitened ``max |z|``) after a chunk means the walkers
#: are running away (an improper posterior) and stops the run. Measured: well-posed
#: posteriors keep every walker within 12.4 (the seed 4-dof chain at 0.1 % and 3 %
#: noise, given or estimated, both likelihoods; a 2-dof chain; 2×2 and 1×1
#: sub-blocks), but an ill-conditioned passive set with 30 % noise (two close points,
#: a Laplace covariance far too narrow in one direction) reached 3.3e3 after 454 steps
#: and is proper; the improper case of ``tests/test_sampler_errors.py`` grows ~10×
#: every 50 steps (20 to 8e10 in 765). The threshold leaves that ill-conditioned case
#: six decades of room.
Z_RUNAWAY = 1e10
_HOW_TO = (
    "fit a band where the dof set is valid (below the limiting frequency that "
    "bayesdsm.diagnose reports), measure more dofs, give the noise, or use "
    "likelihood='dsm' (damping only, exact Gaussian)"
)


def sampler_options(kwargs: dict, n_par: int) -> dict:
    """Validate the ``**sampler`` keyword arguments of :func:`bayesdsm.identify`.

    ``n_walkers`` (even, ≥ n_par + 2; default max(32, min(2·n_par + 2, n_par + 34))), ``n_ensembles``
    (≥ 2, default 4), ``max_steps`` (default 20000), ``min_ess`` (default 400),
    ``max_draws`` (kept draws per chain, default 1000).
    """
    unknown = sorted(set(kwargs) - set(SAMPLER_DEFAULTS))
    if unknown:
        raise ValueError(f"unknown sampler option(s) {unknown}; accepted: {sorted(SAMPLER_DEFAULTS)}")
    opts = {**SAMPLER_DEFAULTS, **kwargs}
    if opts["n_walkers"] is None:
        w = max(32, min(2 * n_par + 2, n_par + 34))
        opts["n_walkers"] = w + w % 2
    w = v.positive_int(opts["n_walkers"], "n_walkers", n_par + 2)
    if w % 2:
        raise ValueError(f"n_walkers must be even; received {w}")
    opts["n_walkers"] = w
    opts["n_ensembles"] = v.positive_int(opts["n_ensembles"], "n_ensembles", 2)
    opts["max_steps"] = v.positive_int(opts["max_steps"], "max_steps", 50)
    opts["min_ess"] = v.positive_int(opts["min_ess"], "min_ess", 1)
    opts["max_draws"] = v.positive_int(opts["max_draws"], "max_draws", 10)
    return opts


@dataclass(frozen=True, eq=False)
class Run:
    """Pooled draws of the independent ensembles and their diagnostics.

    Attributes
    ----------
    theta : ndarray, shape (n_ensembles, n_draw, n_par)
        Kept draws of ``θ``; each ensemble's walkers are concatenated walker after walker.
    lp : ndarray, shape (n_ensembles, n_draw)
        Log-posterior of each draw.
    rhat, ess : ndarray, shape (n_par,)
        Rank-normalised R-hat and bulk ESS across ensembles.
    n_steps, burn, thin : int
    tau : float
        Largest integrated autocorrelation time (steps) over ensembles and parameters.
    acceptance : ndarray, shape (n_ensembles,)
    """

    theta: np.ndarray
    lp: np.ndarray
    rhat: np.ndarray
    ess: np.ndarray
    n_steps: int
    burn: int
    thin: int
    tau: float
    acceptance: np.ndarray


def _independence_move(emcee):
    """Independence Metropolis–Hastings move: standard-normal proposals in whitened space.

    Where the Laplace approximation is good (high acceptance) this decorrelates in a
    few steps; where it is poor the differential-evolution moves still mix. (A
    multivariate-t proposal was tried: its radial mismatch lowers the acceptance,
    increasingly with the dimension.)
    """

    def proposal(z: np.ndarray, random) -> tuple[np.ndarray, np.ndarray]:
        new = random.standard_normal(z.shape)
        return new, 0.5 * (np.sum(new**2, axis=-1) - np.sum(z**2, axis=-1))

    return emcee.moves.MHMove(proposal)


def _moves(emcee, n_walkers: int, d: int) -> list:
    """Move mixture: half independence MH, half local moves.

    The local half is differential evolution where emcee allows it (≥ 2d walkers),
    else a whitened random-walk Metropolis of scale 2.38/√d.
    """
    if n_walkers >= 2 * d:
        return [
            (emcee.moves.DEMove(), 0.4),
            (emcee.moves.DESnookerMove(), 0.1),
            (_independence_move(emcee), 0.5),
        ]
    rw = emcee.moves.GaussianMove(np.full(d, 2.38**2 / d))
    return [(rw, 0.5), (_independence_move(emcee), 0.5)]


def _initial(logp, d: int, n_walkers: int, gen) -> np.ndarray:
    """``n_walkers`` dispersed starting walkers (whitened, dimension ``d``) with finite log-posterior."""
    need, out = n_walkers, []
    for disp in (_DISPERSION, 1.0, 0.5, 0.25, 0.1):
        for _ in range(5):
            z = disp * gen.standard_normal((4 * n_walkers, d))
            ok = np.isfinite(logp(z))
            out.append(z[ok][:need])
            need -= min(int(ok.sum()), need)
            if need == 0:
                return np.concatenate(out)[:n_walkers]
    raise ValueError(
        "could not place the walkers where the prior is non-zero (M positive definite, "
        "L(ω) positive semidefinite): the least-squares optimum violates the prior; the "
        "data may indicate negative damping (see bayesdsm.diagnose)"
    )


def run_ensembles(
    logp_theta: Callable[[np.ndarray], np.ndarray],
    theta_hat: np.ndarray,
    root: np.ndarray,
    seedseq: np.random.SeedSequence,
    opts: dict,
    progress: bool = False,
) -> Run:
    """Sample ``logp_theta`` with independent emcee ensembles until converged.

    Parameters
    ----------
    logp_theta : callable
        ``(W, n_par) -> (W,)`` log-posterior, ``-inf`` outside the prior's support
        (a NaN counts as ``-inf``).
    theta_hat : ndarray, shape (n_par,)
        Centre of the whitening (posterior mode or mean).
    root : ndarray, shape (n_par, n_par)
        ``L`` with ``L Lᵀ`` an approximate posterior covariance.
    seedseq : numpy.random.SeedSequence
        Source of every random number of the run.
    opts : dict
        Validated options (:func:`sampler_options`).
    progress : bool
        Show a tqdm progress bar.

    Raises
    ------
    ValueError
        No start inside the prior's support (the data may indicate negative damping).
    SamplerError
        A non-finite ``theta_hat`` or ``root``; walkers running away (an improper
        posterior); any error of emcee. The message says what happened and what to do.
    """
    import emcee
    from arviz_stats import ess as az_ess
    from arviz_stats import rhat as az_rhat

    if not (np.all(np.isfinite(theta_hat)) and np.all(np.isfinite(root))):
        raise SamplerError(
            "the sampler's start is not finite (the least-squares mode or its Laplace "
            "covariance holds inf or NaN): the fit did not converge to a usable optimum; " + _HOW_TO
        )

    def logp(z: np.ndarray) -> np.ndarray:
        inside = np.max(np.abs(z), axis=-1) <= Z_MAX
        with np.errstate(over="ignore", invalid="ignore"):
            lp = np.asarray(logp_theta(theta_hat[None] + np.where(inside[:, None], z, 0.0) @ root.T))
        return np.where(inside & ~np.isnan(lp), lp, -np.inf)

    d, W, E = theta_hat.size, opts["n_walkers"], opts["n_ensembles"]
    children = seedseq.spawn(E)
    samplers, states = [], []
    for child in children:
        init_seq, move_seq = child.spawn(2)
        z0 = _initial(logp, d, W, np.random.default_rng(init_seq))
        s = emcee.EnsembleSampler(W, d, logp, vectorize=True, moves=_moves(emcee, W, d))
        s.random_state = np.random.RandomState(int(move_seq.generate_state(1)[0])).get_state()
        samplers.append(s)
        states.append(z0)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=opts["max_steps"], desc="bayesdsm.identify", unit="step")
    steps, chunk = 0, _FIRST_CHUNK
    try:
        while True:
            chunk = min(chunk, opts["max_steps"] - steps)
            for i, s in enumerate(samplers):
                # emcee's check of the walkers' condition number guards a start in a
                # subspace; the start is checked once (``_initial``). Later chunks go on
                # from where the walkers are; walkers running away are caught below.
                try:
                    states[i] = s.run_mcmc(
                        states[i], chunk, progress=False, skip_initial_state_check=steps > 0
                    )
                except Exception as exc:  # noqa: BLE001 - emcee's errors become one clear error
                    raise SamplerError(
                        f"the sampler failed after {steps} steps per ensemble "
                        f"({type(exc).__name__}: {' '.join(str(exc).split())}); " + _HOW_TO
                    ) from exc
            steps += chunk
            _check_runaway(samplers, steps)
            if bar is not None:
                bar.update(chunk)
            run = _diagnose(samplers, steps, theta_hat, root, opts, az_rhat, az_ess, emcee)
            done = (
                run.rhat.max() <= RHAT_MAX
                and run.ess.min() >= opts["min_ess"]
                and steps >= _MIN_TAUS * run.tau
            )
            if done or steps >= opts["max_steps"]:
                return run
            chunk = max(_FIRST_CHUNK, steps // 2)
    finally:
        if bar is not None:
            bar.close()


def _check_runaway(samplers: list, steps: int) -> None:
    """Raise :class:`SamplerError` when a walker is beyond ``Z_RUNAWAY`` (improper posterior)."""
    z = np.stack([s.get_last_sample().coords for s in samplers])  # (E, W, d)
    far = np.max(np.abs(z), axis=(0, 1))  # (d,)
    if far.max() > Z_RUNAWAY:
        raise SamplerError(
            f"the posterior is improper: after {steps} steps per ensemble the walkers have "
            f"run off to {far.max():.3g} Laplace standard deviations from the mode (more than "
            f"{Z_RUNAWAY:g}) and keep going, so the data do not bound some combination of the "
            f"parameters (with flat priors on K, M and the damping, typically a mode of the "
            f"model moving out of the band: the dof set is fitted where it is not valid); " + _HOW_TO
        )


def integrated_time(x: np.ndarray, c: float = 5.0) -> np.ndarray:
    """``emcee.autocorr.integrated_time(x, c, tol=0, quiet=True)``, all series at once.

    ``x``: one ensemble's chain, shape (n_step, n_walker, d); returns τ of each
    parameter, shape (d,). emcee transforms each walker's series of each parameter in
    a Python loop; here one FFT covers them all (the same sums in the same order,
    equal to emcee's to round-off, ~1e-15 of τ), 2-9x faster on identify's sizes.
    A walker that has not moved gives NaN, as in emcee.
    """
    n_t, n_w, n_d = x.shape
    n = 1 << max(n_t - 1, 0).bit_length()  # next power of two >= n_t
    xt = np.ascontiguousarray(np.transpose(x, (2, 1, 0)))  # (d, W, N): each series contiguous
    f = np.fft.fft(xt - xt.mean(axis=-1, keepdims=True), n=2 * n, axis=-1)
    acf = np.fft.ifft(f * np.conjugate(f), axis=-1)[..., :n_t].real
    acf /= acf[..., :1]
    g = np.zeros((n_d, n_t))
    for k in range(n_w):  # walker after walker, as emcee sums them
        g += acf[:, k]
    g /= n_w
    taus = 2.0 * np.cumsum(g, axis=-1) - 1.0
    inside = np.arange(n_t)[None] < c * taus  # Sokal's window: the first lag >= c τ
    win = np.where(inside.any(axis=-1), np.argmin(inside, axis=-1), n_t - 1)
    return taus[np.arange(n_d), win]


def _diagnose(samplers, steps, theta_hat, root, opts, az_rhat, az_ess, emcee) -> Run:
    """Burn-in, thinning, pooling and R-hat/ESS of the chains so far."""
    burn = steps // 4
    chains = np.stack([s.get_chain()[burn:] for s in samplers])  # (E, N, W, d)
    lps = np.stack([s.get_log_prob()[burn:] for s in samplers])  # (E, N, W)
    E, N, W, d = chains.shape
    # A walker that has not moved yet in the kept window has a zero-variance chain and a
    # NaN autocorrelation: no evidence of mixing, so tau = N keeps the run going
    # (12·tau > steps). (Python's max() would silently drop a NaN that is not first.)
    with np.errstate(invalid="ignore", divide="ignore"):
        taus = np.array([integrated_time(c) for c in chains])
    tau = float(N) if not np.all(np.isfinite(taus)) else float(taus.max())
    thin = max(1, int(min(0.5 * tau, N / 20)), int(np.ceil(W * N / opts["max_draws"])))
    z = np.swapaxes(chains[:, ::thin], 1, 2).reshape(E, -1, d)  # walker-major pooling
    lp = np.swapaxes(lps[:, ::thin], 1, 2).reshape(E, -1)
    theta = theta_hat[None, None] + z @ root.T
    rhat = np.asarray(az_rhat(theta, chain_axis=0, draw_axis=1))
    ess = np.asarray(az_ess(theta, chain_axis=0, draw_axis=1))
    acc = np.array([np.mean(s.acceptance_fraction) for s in samplers])
    return Run(theta, lp, rhat, ess, steps, burn, thin, tau, acc)
