"""Tests of bayesdsm.identify: synthesis, likelihoods, exact posterior, sampler, DataTree.

Statistical tolerances: a z-bound of 4.5 on a Gaussian statistic fails with probability
6.8e-6 per comparison, so ≤ 1e-4 for the ≤ 15 comparisons of one test when the code is
right; seeds are fixed, so each test is deterministic.
"""

import warnings

import numpy as np
import pytest
import xarray as xr

import bayesdsm
from bayesdsm.model.layout import Layout
from bayesdsm.posterior.exact import exact_posterior
from bayesdsm.posterior.likelihood import FRFLikelihood
from bayesdsm.posterior.synthesis import receptance, receptance_direct
from bayesdsm.propagation import dsm_data
from bayesdsm.systems import System, random_system, seed_4dof

Z = 4.5


def band(system, n_freq):
    fn = system.natural_frequencies()
    return np.linspace(0.5 * fn[0], 1.3 * fn[-1], n_freq)


def noisy(H, r, rng):
    """Complex noise of std r·|H| (real and imaginary parts r·|H|/√2)."""
    e = rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)
    return H + r * np.abs(H) / np.sqrt(2) * e


# --- synthesis -----------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 5])
@pytest.mark.parametrize("parts", [("C",), ("D",), ("C", "D")])
def test_modal_synthesis_equals_the_inverse_of_the_dynamic_stiffness(n, parts):
    s = random_system(n, seed=n)
    D = 0.03 * s.K
    f = band(s, 50)
    truth = System(s.M, s.K, s.C if "C" in parts else None, D if "D" in parts else None).frf(f)
    kw = {"C": s.C[None] if "C" in parts else None, "D": D[None] if "D" in parts else None}
    w = 2 * np.pi * f
    H = receptance(w, s.K[None], s.M[None], **kw)[0]
    scale = np.abs(truth).max()
    np.testing.assert_allclose(H, truth, rtol=0, atol=1e-10 * scale)
    iu = np.triu_indices(n)
    tri = receptance(w, s.K[None], s.M[None], **kw, tri=True)[0]
    np.testing.assert_allclose(tri, truth[:, iu[0], iu[1]], rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(
        receptance_direct(w, s.K[None], s.M[None], **kw)[0], truth, rtol=0, atol=1e-10 * scale
    )


def test_poly_synthesis_matches_a_system_with_frequency_dependent_loss():
    s = random_system(3, seed=7)
    A0, A2 = 0.01 * s.K, 1e-4 * s.C
    coef = np.stack([A0, s.C, A2])
    truth = System(
        s.M, s.K, L_extra=lambda w: A0 + w[:, None, None] * s.C + (w**2)[:, None, None] * A2
    ).frf(band(s, 40))
    H = receptance(2 * np.pi * band(s, 40), s.K[None], s.M[None], L_coef=coef[None])[0]
    np.testing.assert_allclose(H, truth, rtol=0, atol=1e-10 * np.abs(truth).max())


def test_layout_pack_unpack_roundtrip_is_symmetric():
    rng = np.random.default_rng(0)
    lay = Layout(3, (("K", 1), ("L_coef", 2)), True)
    theta = rng.standard_normal((5, lay.n_par))
    mats = lay.unpack(theta)
    assert mats["K"].shape == (5, 3, 3) and mats["L_coef"].shape == (5, 2, 3, 3)
    np.testing.assert_array_equal(mats["K"], np.swapaxes(mats["K"], -1, -2))
    back = lay.pack({k: v[1] for k, v in mats.items()}, mats["log_scale"][1])
    np.testing.assert_array_equal(back, theta[1])


# --- likelihoods -----------------------------------------------------------------------
@pytest.mark.parametrize("absolute", [False, True])
def test_dsm_variance_matches_monte_carlo_at_small_noise(rng, absolute):
    s = random_system(3, seed=11)
    f = band(s, 4)
    H = s.frf(f)
    sigma = 1e-6 * np.abs(H) if not absolute else 1e-6 * np.abs(H).mean() * np.ones(H.shape)
    y, var = dsm_data(H, sigma)
    R = 20000
    e = rng.standard_normal((R, *H.shape)) + 1j * rng.standard_normal((R, *H.shape))
    S = np.linalg.inv(H[None] + sigma / np.sqrt(2) * e)
    iu = np.triu_indices(3)
    Ls = 0.5 * (S + np.swapaxes(S, -1, -2)).imag[..., iu[0], iu[1]]
    assert np.all(np.abs(Ls.mean(axis=0) - y) <= Z * np.sqrt(var / R))
    # The sample variance of R Gaussian draws has relative sd √(2/R) = 1 %.
    assert np.all(np.abs(Ls.var(axis=0) / var - 1.0) <= Z * np.sqrt(2 / R))


def test_frf_likelihood_pairing_equals_the_full_complex_gaussian(rng):
    s = random_system(3, seed=5)
    f = band(s, 30)
    H = noisy(s.frf(f), 1e-3, rng)
    sigma = 1e-3 * np.abs(H)
    lay = Layout(3, (("K", 1), ("M", 1), ("C", 1)), False)
    lik = FRFLikelihood(H, 2 * np.pi * f, sigma, lay, 2 * np.pi * f[[0, -1]])
    theta = lay.pack({"K": s.K, "M": s.M, "C": s.C})
    direct = -np.sum(np.abs(s.frf(f) - H) ** 2 / sigma**2, axis=(1, 2)) - np.sum(
        np.log(np.pi * sigma**2), axis=(1, 2)
    )
    np.testing.assert_allclose(lik.pointwise(theta[None])[0], direct, rtol=1e-10)


def test_frf_prior_rejects_indefinite_mass_and_negative_damping():
    s = random_system(2, seed=5)
    f = band(s, 10)
    lay = Layout(2, (("K", 1), ("M", 1), ("C", 1)), False)
    lik = FRFLikelihood(s.frf(f), 2 * np.pi * f, np.abs(s.frf(f)) * 1e-3, lay, 2 * np.pi * f[[0, -1]])
    good = lay.pack({"K": s.K, "M": s.M, "C": s.C})
    bad_m = lay.pack({"K": s.K, "M": -s.M, "C": s.C})
    bad_c = lay.pack({"K": s.K, "M": s.M, "C": -s.C})
    lp = lik(np.stack([good, bad_m, bad_c]))
    assert np.isfinite(lp[0]) and np.isneginf(lp[1]) and np.isneginf(lp[2])


def test_exact_posterior_is_weighted_least_squares(rng):
    X = np.stack([np.linspace(1, 2, 30), np.ones(30)], axis=1)
    y = rng.standard_normal((30, 4))
    var = rng.uniform(0.5, 2.0, (30, 4))
    ex = exact_posterior(X, y, var, known=True)
    for t in range(4):
        Xw = X / np.sqrt(var[:, t : t + 1])
        beta = np.linalg.lstsq(Xw, y[:, t] / np.sqrt(var[:, t]), rcond=None)[0]
        np.testing.assert_allclose(ex.mean[:, t], beta, rtol=1e-12)
        np.testing.assert_allclose(ex.cov[t], np.linalg.inv(Xw.T @ Xw), rtol=1e-12)


# --- identify: DSM likelihood against the exact posterior ------------------------------
def _dsm_case(model, noise, seed, order=None):
    s = random_system(3 if model == "viscous" else 2, seed=seed)
    f = band(s, 60)
    H = noisy(s.frf(f), 1e-3, np.random.default_rng(seed))
    res = bayesdsm.identify(H, f, model=model, likelihood="dsm", noise=noise, seed=seed, order=order)
    y, var = dsm_data(H, 1e-3 * np.abs(H) if noise is not None else np.abs(H))
    w = 2 * np.pi * f
    X = {
        "viscous": w[:, None],
        "structural": np.ones((w.size, 1)),
        "viscous+structural": np.stack([w, np.ones_like(w)], axis=1),
        "poly": np.stack([np.ones_like(w), w], axis=1),
    }[model]
    return s, res, exact_posterior(X, y, var, known=noise is not None)


@pytest.mark.parametrize(
    ("model", "noise", "order"),
    [
        ("viscous", 1e-3, None),
        ("viscous", None, None),
        ("viscous+structural", 1e-3, None),
        ("structural", None, None),
        ("poly", 1e-3, 1),
    ],
)
def test_emcee_agrees_with_the_exact_gaussian_posterior(model, noise, order):
    import arviz as az

    _, res, ex = _dsm_case(model, noise, seed=3, order=order)
    assert res.converged
    names = {
        "viscous": ["C"],
        "viscous+structural": ["C", "D"],
        "structural": ["D"],
        "poly": ["L_coef"],
    }[model]
    n = res.draws(names[0]).shape[-1]
    iu = np.triu_indices(n)
    ess = az.ess(res.idata, var_names=names)
    # Draws of each coefficient p as (n_samples, T), with its ESS per element.
    blocks = (
        [(res.draws(nm)[:, iu[0], iu[1]], ess[nm].values[iu[0], iu[1]]) for nm in names]
        if model != "poly"
        else [
            (res.draws("L_coef")[:, p][:, iu[0], iu[1]], ess["L_coef"].values[p][iu[0], iu[1]])
            for p in range(2)
        ]
    )
    for p, (d, e) in enumerate(blocks):
        sd = ex.sd[p]
        # MC error of a mean: sd/√ESS; of an sd: ≈ sd/√(2·ESS) (Gaussian, ESS of x² ≥ x's).
        assert np.all(np.abs(d.mean(axis=0) - ex.mean[p]) <= Z * sd / np.sqrt(e)), p
        assert np.all(np.abs(d.std(axis=0) / sd - 1) <= Z / np.sqrt(2 * e)), p


# --- identify: FRF likelihood, 4-dof end to end --------------------------------------------
@pytest.fixture(scope="module")
def frf4():
    s = seed_4dof()
    f = np.linspace(5.0, 120.0, 240)
    H = noisy(s.frf(f), 1e-3, np.random.default_rng(42))
    return s, f, H, bayesdsm.identify(H, f, noise=1e-3, seed=1)


def test_frf_4dof_converges_and_covers_the_truth(frf4):
    s, f, H, res = frf4
    assert res.converged and res.rhat_max <= 1.01 and res.ess_min >= 400
    for name, truth in (("C", s.C), ("K", s.K), ("M", s.M)):
        d = res.draws(name)
        z = (d.mean(axis=0) - truth) / d.std(axis=0)
        assert np.all(np.abs(z) <= Z), (name, z)
    # Theory (the seed's Sec. 3): inverting H amplifies noise; fitting H does not.
    err_frf = np.linalg.norm(res.mean("C") - s.C)
    err_dsm = np.linalg.norm(bayesdsm.dsm(H, f).C - s.C)
    assert err_frf < err_dsm


def test_datatree_groups_dims_and_loo(frf4):
    import arviz as az

    s, f, H, res = frf4
    tree = res.idata
    assert {"posterior", "log_likelihood", "observed_data", "sample_stats"} <= set(tree.children)
    for name in ("C", "K", "M"):
        assert tree["posterior"][name].dims == ("chain", "draw", "row", "col")
    assert tree["log_likelihood"]["H"].dims == ("chain", "draw", "freq")
    assert tree["log_likelihood"]["H"].shape[-1] == f.size
    np.testing.assert_array_equal(tree["observed_data"]["H"].values, H)
    np.testing.assert_array_equal(
        tree["posterior"]["freq"].values
        if "freq" in tree["posterior"].coords
        else tree["log_likelihood"]["freq"].values,
        f,
    )
    assert tree["posterior"].sizes["chain"] == 4
    with warnings.catch_warnings():
        # Lines at a resonance are influential: PSIS may report Pareto k > 0.7 there.
        warnings.simplefilter("ignore", UserWarning)
        loo = az.loo(tree)
    assert np.isfinite(loo.elpd) and loo.n_data_points == f.size
    d = res.draws("C")
    assert d.shape == (4 * tree["posterior"].sizes["draw"], 4, 4)
    lo, hi = res.interval("C", prob=0.9)
    assert lo.shape == (4, 4) and np.all(lo <= res.mean("C")) and np.all(res.mean("C") <= hi)
    with pytest.raises(ValueError, match="name"):
        res.draws("X")
    with pytest.raises(ValueError, match="prob"):
        res.interval("C", prob=1.5)
    Ld = res.L()
    assert Ld.shape == (d.shape[0], f.size, 4, 4)
    np.testing.assert_allclose(Ld[:, 7], 2 * np.pi * f[7] * d, rtol=1e-14)
    table = res.summary()
    assert len(table) == 3 * 16


def test_netcdf_roundtrip_is_lossless(frf4, tmp_path):
    res = frf4[3]
    path = res.to_netcdf(tmp_path / "post.nc")
    back = bayesdsm.load(path)
    assert isinstance(back, bayesdsm.Identification)
    assert back.converged == res.converged and back.rhat_max == res.rhat_max
    for group in res.idata.children:
        a, b = res.idata[group].to_dataset(), back.idata[group].to_dataset()
        assert set(a.variables) == set(b.variables)
        for name in a.variables:
            assert a[name].dtype == b[name].dtype and a[name].dims == b[name].dims
            np.testing.assert_array_equal(a[name].values, b[name].values)
    assert set(res.idata.attrs) == set(back.idata.attrs)
    for k, val in res.idata.attrs.items():
        np.testing.assert_array_equal(np.asarray(back.idata.attrs[k]), np.asarray(val))
    with pytest.raises(ValueError, match="path"):
        bayesdsm.load(tmp_path / "missing.nc")
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(tmp_path / "other.nc", engine="h5netcdf")
    with pytest.raises(ValueError, match="to_netcdf"):
        bayesdsm.load(tmp_path / "other.nc")


# --- other models, kinds, seeds ------------------------------------------------------
@pytest.mark.parametrize(
    ("model", "order"), [("structural", None), ("viscous+structural", None), ("poly", 1)]
)
def test_frf_other_models_recover_the_truth(model, order):
    s0 = random_system(2, seed=21)
    D = 0.02 * s0.K if model != "poly" else None
    s = System(s0.M, s0.K, s0.C if model != "structural" else None, D)
    f = band(s, 80)
    H = noisy(s.frf(f), 1e-3, np.random.default_rng(2))
    res = bayesdsm.identify(H, f, model=model, order=order, noise=1e-3, seed=4)
    assert res.converged
    truths = {
        "structural": {"D": D},
        "viscous+structural": {"C": s.C, "D": D},
        "poly": {"L_coef": np.stack([np.zeros((2, 2)), s.C])},
    }[model]
    for name, truth in truths.items():
        d = res.draws(name)
        assert np.all(np.abs(d.mean(axis=0) - truth) <= Z * d.std(axis=0)), name
    Ld = res.L(f[:3])
    L_true = s.L(f[:3])
    assert Ld.shape == (res.draws(next(iter(truths))).shape[0], 3, 2, 2)
    assert np.all(np.abs(Ld.mean(axis=0) - L_true) <= Z * Ld.std(axis=0) + 1e-12)
    if model == "poly":
        assert res.idata["posterior"]["L_coef"].dims == ("chain", "draw", "order", "row", "col")


def test_mobility_input_is_converted_to_receptance():
    s = random_system(2, seed=8)
    f = band(s, 60)
    H = noisy(s.frf(f), 1e-3, np.random.default_rng(8))
    Hmob = H * (2j * np.pi * f)[:, None, None]
    res = bayesdsm.identify(Hmob, f, kind="mobility", likelihood="dsm", noise=1e-3, seed=1)
    np.testing.assert_allclose(res.idata["observed_data"]["H"].values, H, rtol=1e-13)
    d = res.draws("C")
    assert np.all(np.abs(d.mean(axis=0) - s.C) <= Z * d.std(axis=0))


def test_same_seed_is_bit_identical_and_progress_bar_runs():
    s = random_system(2, seed=9)
    f = band(s, 40)
    H = noisy(s.frf(f), 1e-3, np.random.default_rng(9))
    a = bayesdsm.identify(H, f, likelihood="dsm", noise=None, seed=5)
    b = bayesdsm.identify(H, f, likelihood="dsm", noise=None, seed=5, progress=True)
    c = bayesdsm.identify(H, f, likelihood="dsm", noise=None, seed=6)
    np.testing.assert_array_equal(a.draws("C"), b.draws("C"))
    np.testing.assert_array_equal(a.draws("noise_scale"), b.draws("noise_scale"))
    assert not np.array_equal(a.draws("C"), c.draws("C"))


def test_convergence_warning_when_the_budget_is_too_small():
    s = random_system(2, seed=9)
    f = band(s, 40)
    H = noisy(s.frf(f), 1e-3, np.random.default_rng(9))
    with pytest.warns(bayesdsm.ConvergenceWarning, match="R-hat"):
        res = bayesdsm.identify(H, f, likelihood="dsm", noise=1e-3, seed=1, max_steps=50, min_ess=10**6)
    assert not res.converged


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"walkers": 10}, ValueError, "walkers"),
        ({"n_walkers": 33}, ValueError, "n_walkers"),
        ({"n_walkers": 4}, ValueError, "n_walkers"),
        ({"n_ensembles": 1}, ValueError, "n_ensembles"),
        ({"model": "maxwell"}, ValueError, "model"),
        ({"likelihood": "psd"}, ValueError, "likelihood"),
        ({"order": 2}, ValueError, "order"),
        ({"model": "poly"}, ValueError, "order"),
        ({"noise": -0.1}, ValueError, "noise"),
        ({"kind": "velocity"}, ValueError, "kind"),
        ({"progress": "yes"}, TypeError, "progress"),
        ({"seed": "x"}, TypeError, "seed"),
    ],
)
def test_bad_input_is_rejected_by_name(kwargs, exc, match):
    s = random_system(2, seed=1)
    f = band(s, 20)
    with pytest.raises(exc, match=match):
        bayesdsm.identify(s.frf(f), f, **kwargs)


def test_bad_arrays_are_rejected():
    s = random_system(2, seed=1)
    f = band(s, 20)
    with pytest.raises(TypeError, match="H"):
        bayesdsm.identify(s.frf(f).real, f)
    with pytest.raises(ValueError, match="freqs"):
        bayesdsm.identify(s.frf(f), f[:-1])
    with pytest.raises(ValueError, match="singular"):
        bayesdsm.identify(np.ones((20, 2, 2), dtype=complex), f)


@pytest.mark.parametrize(
    ("blocks", "order"), [((("C", 1),), None), ((("C", 1), ("D", 1)), None), ((("L_coef", 3),), 2)]
)
def test_analytic_jacobian_matches_finite_differences(rng, blocks, order):
    s = random_system(3, seed=13)
    f = band(s, 25)
    H = noisy(s.frf(f), 1e-3, rng)
    lay = Layout(3, (("K", 1), ("M", 1), *blocks), False)
    lik = FRFLikelihood(H, 2 * np.pi * f, 1e-3 * np.abs(H), lay, 2 * np.pi * f[[0, -1]])
    mats = {
        "K": s.K,
        "M": s.M,
        "C": s.C,
        "D": 0.01 * s.K,
        "L_coef": np.stack([0.01 * s.K, s.C, 1e-5 * s.C]),
    }
    theta = lay.pack(mats)
    J = lik.jacobian(theta)
    h = 1e-6 * lay.block_scale(theta)
    steps = theta[None] + np.diag(h)
    fd = ((lik.residuals(steps) - lik.residuals(theta[None] - np.diag(h))) / (2 * h[:, None])).T
    # Central differences: truncation O(h²) ≈ 1e-12 relative, rounding ≈ 1e-16/1e-6.
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-6 * np.abs(J).max())
    A, g = lik.normal_equations(theta)
    r = lik.residuals(theta[None])[0]
    np.testing.assert_allclose(A, J.T @ J, rtol=0, atol=1e-10 * np.abs(A).max())
    np.testing.assert_allclose(g, J.T @ r, rtol=0, atol=1e-10 * np.abs(J.T @ r).max())


def test_absolute_noise_array_equals_the_relative_level():
    s = random_system(2, seed=14)
    f = band(s, 40)
    H = noisy(s.frf(f), 1e-3, np.random.default_rng(14))
    a = bayesdsm.identify(H, f, likelihood="dsm", noise=1e-3, seed=2)
    b = bayesdsm.identify(H, f, likelihood="dsm", noise=1e-3 * np.abs(H), seed=2)
    np.testing.assert_array_equal(a.draws("C"), b.draws("C"))


def test_conjugated_frf_violates_the_passivity_prior():
    s = random_system(2, seed=15)
    f = band(s, 40)
    H = noisy(s.frf(f), 1e-3, np.random.default_rng(15))
    with pytest.warns(bayesdsm.ConventionWarning), pytest.raises(ValueError, match="negative damping"):
        bayesdsm.identify(np.conj(H), f, noise=1e-3, seed=1)


def test_a_walker_stuck_since_burn_in_is_not_converged(rng):
    import emcee
    from arviz_stats import ess, rhat

    from bayesdsm.posterior.sampler import _MIN_TAUS, _diagnose

    class Fake:
        def __init__(self, chain):
            self.chain = chain
            self.acceptance_fraction = np.full(chain.shape[1], 0.5)

        def get_chain(self):
            return self.chain

        def get_log_prob(self):
            return -0.5 * np.sum(self.chain**2, axis=-1)

    chains = rng.standard_normal((4, 200, 8, 2))
    chains[0, 20:, 3] = chains[0, 20, 3]  # one walker never moves after step 20
    opts = {"max_draws": 1000}
    run = _diagnose([Fake(c) for c in chains], 200, np.zeros(2), np.eye(2), opts, rhat, ess, emcee)
    assert run.n_steps < _MIN_TAUS * run.tau  # the runner keeps sampling


def test_modal_synthesis_of_a_free_free_chain_with_rigid_body_mode():
    # The double zero pole makes the eigenvector matrix ill-conditioned (cond ~ 1e5 here);
    # the synthesis must stay far below any realistic noise level (1e-5 relative).
    s = bayesdsm.seed_6dof()
    f = np.linspace(1.0, 150.0, 240)
    truth = s.frf(f)
    H = receptance(2 * np.pi * f, s.K[None], s.M[None], C=s.C[None])[0]
    assert np.abs(H - truth).max() <= 1e-7 * np.abs(truth).max()


def test_low_snr_data_are_fitted_from_the_modal_start():
    # At 1 % noise of the element's dynamic range ("range" reading; the noise exceeds
    # |H| near the anti-resonances) the fit from the DSM start (DSM error of C: 134 %)
    # stops outside the prior's support with a misfit 140 times the noise floor; before
    # the modal start, identify centred the walkers on its projection and did not
    # converge (R-hat 1.14 in 20000 steps, error 33x the truth). From the peaks of H the
    # fit reaches the noise floor: the posterior must converge, stay inside the prior
    # and beat the DSM estimate (its error is 10-17x smaller on seeds 2-5; asserted:
    # smaller at all, which fails for a posterior centred on a wrong optimum).
    s = bayesdsm.seed_4dof()
    f = 0.5 * np.arange(1, 241)
    H0 = s.frf(f)
    std = bayesdsm.noise_std(H0, 1e-2, reading="range")
    H = bayesdsm.add_noise(H0, std, seed=np.random.default_rng(2))
    res = bayesdsm.identify(H, f, noise=std, seed=0, max_steps=4000)
    assert res.converged
    assert np.all(np.linalg.eigvalsh(res.draws("C")) >= 0)  # every draw inside the prior

    def err(C):
        return np.linalg.norm(C - s.C) / np.linalg.norm(s.C)

    assert err(res.mean("C")) < err(bayesdsm.dsm(H, f).C)


def _close_points_system():
    """Two modes seen at two close points: M, K, C exact from Φ, passive, cond(M) ~ 1e5.

    ``H = Φ diag(1/(Ω² − ω² + 2jσω)) Φᵀ`` is exactly ``(K − ω²M + jωC)⁻¹`` with
    ``M = Φ⁻ᵀΦ⁻¹``, ``K = Φ⁻ᵀΩ²Φ⁻¹``, ``C = Φ⁻ᵀ diag(2σ) Φ⁻¹``. The numbers are the
    first two modes of the hammer-row model of studies/ufsc_beam.py at points 2 and 3
    (mass-normalised shapes, Hz, 1/s): nearly parallel shapes, cond(M) 2.7e5.
    """
    Phi = np.array([[0.2296, 0.4211], [0.4725, 0.8567]])  # rows: points; columns: modes
    Pi = np.linalg.inv(Phi)
    W = 2 * np.pi * np.array([17.03, 69.03])
    sig = np.array([3.09, 3.06])
    return System(M=Pi.T @ Pi, K=Pi.T @ np.diag(W**2) @ Pi, C=Pi.T @ np.diag(2 * sig) @ Pi)


def test_projection_leaves_a_positive_definite_matrix_unchanged():
    from bayesdsm.model.damping import psd_project as _psd

    s = _close_points_system()
    assert np.linalg.cond(s.M) > 1e5
    assert np.array_equal(_psd(s.M), s.M)  # feasible however ill-conditioned: untouched
    bad = np.array([[1.0, 0.0], [0.0, -0.5]])
    lam = np.linalg.eigvalsh(_psd(bad))
    assert lam[0] > 0 and lam[0] <= 1e-8 and np.isclose(lam[1], 1.0)


@pytest.mark.slow  # ~1 min: a long chain on an ill-conditioned set
def test_frf_posterior_of_an_ill_conditioned_passive_set_holds_its_damping():
    # Before the projection left feasible starts alone, the DSM start (exact here) had its
    # small eigenvalues of M and C clipped to 1e-3 of the largest; the least-squares fit
    # ran from a different system and identify refused the data ("net negative
    # damping"). Noise-free H with a declared noise of 30 % of |H| (what the UFSC study
    # declares for its model-synthesised sets): the posterior must hold the true C, each
    # element within Z posterior sd (module docstring). It mixes slowly on such a set
    # (R-hat 1.03-1.04 after 12000 steps for 2 of 3 seeds, means within 1 sd of the
    # truth): the ConvergenceWarning is allowed, the refusal is not.
    s = _close_points_system()
    f = np.arange(1.0, 101.0)
    H = s.frf(f)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bayesdsm.ConvergenceWarning)
        res = bayesdsm.identify(H, f, noise=0.3 * np.abs(H), seed=0, max_steps=4000)
    d = res.draws("C")
    z = np.abs(d.mean(axis=0) - s.C) / d.std(axis=0)
    assert np.all(z <= Z), z
    # ... and be informative: a chain drifting along an unbounded direction would pass the
    # z-bound with sds orders of magnitude above |C| (measured here: 16 %). The fragile
    # quantity, the small eigenvalue of C (the damping of the points' difference), must
    # lie inside the draws' 1-99 % range.
    assert np.all(d.std(axis=0) < 0.5 * np.abs(s.C))
    small = np.linalg.eigvalsh(d)[:, 0]
    lo, hi = np.quantile(small, [0.01, 0.99])
    assert lo <= np.linalg.eigvalsh(s.C)[0] <= hi


def test_frf_likelihood_far_out_in_the_noise_scale_is_zero_density_not_nan():
    # emcee stops on a NaN log-probability ("Probability function returned NaN"): a walker
    # at log s = ±800 (s² over/underflows) must get -inf, with no RuntimeWarning
    # (pytest turns warnings into errors).
    s = seed_4dof()
    f = np.linspace(5.0, 60.0, 40)
    H = s.frf(f)
    layout = Layout(4, (("K", 1), ("M", 1), ("C", 1)), True)
    lik = FRFLikelihood(H, 2 * np.pi * f, 1e-3 * np.abs(H), layout, 2 * np.pi * f[[0, -1]])
    base = layout.pack({"K": s.K, "M": s.M, "C": s.C}, 0.0)
    theta = np.repeat(base[None], 3, axis=0)
    theta[1, -1], theta[2, -1] = 800.0, -800.0
    lp = lik(theta)
    assert np.isfinite(lp[0]) and not np.any(np.isnan(lp))
    assert lp[1] < lp[0] and lp[2] == -np.inf


def test_frf_fit_of_an_ill_conditioned_set_reaches_its_optimum():
    # The least-squares optimum can be no worse than the truth. On two close points at
    # 1 % noise a plain Levenberg-Marquardt fit stopped at cost 748 against 589 at the
    # truth (a curved valley of a normal matrix of condition 1e10); the fit must now get
    # to at most the truth's cost.
    from bayesdsm.posterior.laplace import frf_mode
    from bayesdsm.posterior.start import modal_start

    s = _close_points_system()
    f = np.arange(1.0, 101.0)
    w = 2 * np.pi * f
    H0 = s.frf(f)
    H = noisy(H0, 0.01, np.random.default_rng(3))
    layout = Layout(2, (("K", 1), ("M", 1), ("C", 1)), False)
    lik = FRFLikelihood(H, w, 0.01 * np.abs(H0), layout, w[[0, -1]])
    start = layout.pack(modal_start(H, w, [("C", 1)]))
    theta, _ = frf_mode(lik, start)
    truth = layout.pack({"K": s.K, "M": s.M, "C": s.C})

    def cost(t):
        return float(np.sum(lik.residuals(t) ** 2))

    assert cost(theta) <= cost(truth)
