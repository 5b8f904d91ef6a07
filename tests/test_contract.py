"""Conformance of the package to /work/shared/CONTRACT.md, for every public name.

Two parts: (1) names, result fields, shapes and conventions of the contract; (2) boundary
robustness: every bad input of a table raises ``ValueError`` or ``TypeError`` whose message
names the offending argument, never ``LinAlgError``, ``IndexError``, ``KeyError`` or
``AssertionError`` from inside.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import bayesdsm as bd

F = np.linspace(2.0, 40.0, 24)
_M2, _K2 = bd.chain([1.0, 1.5], [4e3, 3e3])
SYS2 = bd.System(_M2, _K2, C=np.array([[3.0, -1.0], [-1.0, 1.0]]))
H2 = SYS2.frf(F)
SYS3 = bd.seed_4dof()
F4 = np.linspace(1.0, 100.0, 40)
H4 = SYS3.frf(F4)

CONTRACT_NAMES = (
    "dsm",
    "identify",
    "load",
    "estimate_frf",
    "noise_std",
    "add_noise",
    "monte_carlo",
    "diagnose",
    "advise_dofs",
    "criticize",
    "identify_many",
    "criticize_many",
    "Failure",
    "BayesDSMWarning",
)


# --- names --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", CONTRACT_NAMES)
def test_contract_names_are_exported_and_callable(name):
    assert name in bd.__all__
    assert callable(getattr(bd, name))


def test_warnings_subclass_the_package_warning():
    warns = [getattr(bd, n) for n in dir(bd) if n.endswith("Warning")]
    assert len(warns) >= 4
    for w in warns:
        assert issubclass(w, bd.BayesDSMWarning) and issubclass(w, Warning)


# --- dsm -----------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["receptance", "mobility", "accelerance"])
@pytest.mark.parametrize(
    ("damping", "order"),
    [("viscous", None), ("structural", None), ("viscous+structural", None), ("poly", 2)],
)
def test_dsm_fields_and_shapes(kind, damping, order):
    n_freq, n = H4.shape[:2]
    p = {"receptance": 0, "mobility": 1, "accelerance": 2}[kind]
    H = H4 * ((2j * np.pi * F4) ** p)[:, None, None]
    r = bd.dsm(H, F4, kind=kind, damping=damping, order=order)
    assert isinstance(r, bd.DSMResult)
    np.testing.assert_array_equal(r.freqs, F4)
    assert r.S.shape == (n_freq, n, n) and np.iscomplexobj(r.S)
    assert r.L.shape == (n_freq, n, n) and not np.iscomplexobj(r.L)
    assert r.K.shape == (n, n) and r.M.shape == (n, n)
    has_c = damping in ("viscous", "viscous+structural")
    has_d = damping in ("structural", "viscous+structural")
    assert (r.C is not None) == has_c and (r.D is not None) == has_d
    assert (r.coef is not None) == (damping == "poly")
    for m in (r.C, r.D):
        assert m is None or m.shape == (n, n)
    if r.coef is not None:
        assert r.coef.shape == (order + 1, n, n)
    # S is the receptance's inverse, whatever kind came in: K and M of the truth
    np.testing.assert_allclose(r.S, np.linalg.inv(H4), rtol=1e-9, atol=0)


def test_conjugated_frf_flips_the_sign_of_L():
    """``L = Imag H⁻¹`` of a passive receptance is PSD; ``conj(H)`` gives ``−L`` exactly."""
    L = bd.dsm(H4, F4).L
    with pytest.warns(bd.ConventionWarning, match="conjugated"):
        Lc = bd.dsm(np.conj(H4), F4).L
    eig = np.linalg.eigvalsh(0.5 * (L + np.swapaxes(L, 1, 2)))
    # PSD up to round-off of the inverse (relative 1e-9 of the largest eigenvalue per line)
    assert np.all(eig >= -1e-9 * np.abs(eig).max(axis=1, keepdims=True))
    np.testing.assert_allclose(Lc, -L, rtol=1e-12, atol=1e-12 * np.abs(L).max())


# --- noise convention ------------------------------------------------------------------------
def test_noise_float_means_complex_std_r_abs_H():
    r = 1e-2
    sd = bd.noise_std(H4, r)
    np.testing.assert_allclose(sd, r * np.abs(H4), rtol=1e-15)
    R = 4000
    Hn = bd.add_noise(H4, sd, seed=3, size=R)
    e = (Hn - H4) / sd
    # real and imaginary parts each have variance 1/2; the sample variance over
    # R·n_freq·16 = 2.56e6 values has relative sd √(2/N) ≈ 9e-4: 6e-3 is > 6 sd
    for part in (e.real, e.imag):
        assert abs(part.var() - 0.5) < 6e-3 * 0.5
    assert abs(np.mean(np.abs(e) ** 2) - 1.0) < 6e-3
    # real and imaginary parts uncorrelated: |corr| sd ≈ 1/√N ≈ 6e-4
    assert abs(np.mean(e.real * e.imag)) < 4e-3


def test_noise_seed_is_bit_reproducible():
    sd = bd.noise_std(H4, 1e-3)
    a = bd.add_noise(H4, sd, seed=11, size=3)
    b = bd.add_noise(H4, sd, seed=np.random.default_rng(11), size=3)
    np.testing.assert_array_equal(a, b)


def test_monte_carlo_fields_and_shapes():
    n_freq, n = H4.shape[:2]
    mc = bd.monte_carlo(H4, F4, level=1e-4, n_real=40, seed=1)
    assert isinstance(mc, bd.MonteCarloResult)
    assert mc.C.shape == (40, n, n) and mc.K.shape == (40, n, n) and mc.M.shape == (40, n, n)
    assert mc.L_mean.shape == (n_freq, n, n) and mc.L_std.shape == (n_freq, n, n)
    assert mc.L_quantiles.shape == (3, n_freq, n, n)
    again = bd.monte_carlo(H4, F4, level=1e-4, n_real=40, seed=1)
    np.testing.assert_array_equal(mc.C, again.C)


# --- estimate_frf ----------------------------------------------------------------------------
def test_estimate_frf_fields_and_shapes():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3, 256, 2))
    y = np.stack([x[..., 0] + 0.5 * x[..., 1], 2 * x[..., 1], x[..., 0]], axis=-1)
    for method in ("H1", "H2", "Hv"):
        est = bd.estimate_frf(x, y, 100.0, method=method, window="hann", nperseg=64)
        assert isinstance(est, bd.FRFEstimate)
        assert est.freqs.ndim == 1 and np.all(est.freqs > 0) and np.all(np.diff(est.freqs) > 0)
        assert est.H.shape == (est.freqs.size, 3, 2) and np.iscomplexobj(est.H)
        assert est.coherence.shape == (est.freqs.size, 3)
        # noise-free linear, frequency-independent system: H exact, coherence 1
        np.testing.assert_allclose(
            est.H, np.broadcast_to([[1, 0.5], [0, 2], [1, 0]], est.H.shape), atol=1e-9
        )
        np.testing.assert_allclose(est.coherence, 1.0, atol=1e-9)


# --- identify ----------------------------------------------------------------------------------
def _identify(H, **kw):
    """A tiny, fast run; whether it converged is checked separately (type only)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.ConvergenceWarning)
        return bd.identify(H, F, likelihood="dsm", noise=1e-3, n_ensembles=2, **kw)


@pytest.fixture(scope="module")
def ident():
    # 2 dofs, known noise, DSM likelihood: 3 damping parameters
    Hn = bd.add_noise(H2, bd.noise_std(H2, 1e-3), seed=5)
    return _identify(Hn, seed=1, n_walkers=16, max_steps=2000, min_ess=50, max_draws=100)


def test_identify_datatree_groups_and_dims(ident):
    import xarray as xr

    dt = ident.idata
    assert isinstance(dt, xr.DataTree)
    for group in ("posterior", "log_likelihood", "observed_data", "sample_stats"):
        assert group in dt.children, group
    post = dt["posterior"]
    assert post["C"].dims == ("chain", "draw", "row", "col")
    assert post["C"].shape[2:] == (2, 2)
    ll = dt["log_likelihood"]["H"]
    assert ll.dims == ("chain", "draw", "freq") and ll.shape[2] == F.size


def test_identify_accessors(ident):
    d = ident.draws("C")
    assert d.ndim == 3 and d.shape[1:] == (2, 2)
    assert ident.mean("C").shape == (2, 2)
    lo, hi = ident.interval("C", prob=0.9)
    assert lo.shape == hi.shape == (2, 2) and np.all(lo <= hi)
    # equal-tailed: 5 % and 95 % quantiles of the draws
    np.testing.assert_allclose(lo, np.quantile(d, 0.05, axis=0), rtol=1e-12)
    np.testing.assert_allclose(hi, np.quantile(d, 0.95, axis=0), rtol=1e-12)
    assert isinstance(ident.converged, bool)
    assert np.isfinite(ident.rhat_max) and np.isfinite(ident.ess_min)
    assert ident.summary() is not None
    # truth inside a generous interval of a 2-dof, 0.1 % noise posterior
    lo, hi = ident.interval("C", prob=0.999)
    span = hi - lo
    assert np.all((SYS2.C >= lo - span) & (SYS2.C <= hi + span))


def test_identify_netcdf_roundtrip(ident, tmp_path):
    path = ident.to_netcdf(tmp_path / "post.nc")
    back = bd.load(path)
    np.testing.assert_array_equal(back.draws("C"), ident.draws("C"))
    assert back.rhat_max == ident.rhat_max and back.converged == ident.converged


def test_identify_poly_coef_dims():
    res = _identify(
        H2, model="poly", order=1, seed=2, n_walkers=24, max_steps=1000, min_ess=20, max_draws=50
    )
    assert res.idata["posterior"]["L_coef"].dims == ("chain", "draw", "order", "row", "col")
    assert res.draws("L_coef").shape[1:] == (2, 2, 2)


# --- diagnose ----------------------------------------------------------------------------------
FLAG_KINDS = (
    "below_noise_floor",
    "negative_damping",
    "non_reciprocal",
    "incompleteness",
    "weak_mode",
    "conjugated",
)


def _check_diagnosis(d, H, f):
    n_freq, n = H.shape[:2]
    assert isinstance(d, bd.Diagnosis)
    sv = d.singular_values
    assert sv.shape == (n_freq, n) and sv.dtype == float
    assert np.all(np.diff(sv, axis=1) <= 0), "singular values must descend on every line"
    np.testing.assert_allclose(sv, np.linalg.svd(H, compute_uv=False), rtol=1e-10)
    dsv = d.dsm_singular_values
    assert dsv.shape == (n_freq, n) and np.all(np.diff(dsv, axis=1) <= 0)
    # S = H⁻¹ (receptance, non-singular here): its singular values are 1/σ of H reversed
    np.testing.assert_allclose(dsv, 1.0 / sv[:, ::-1], rtol=1e-10)
    assert d.condition.shape == (n_freq,)
    np.testing.assert_allclose(d.condition, sv[:, 0] / sv[:, -1], rtol=1e-12)
    assert d.noise_floor is None or (d.noise_floor.shape == (n_freq,) and np.all(d.noise_floor > 0))
    lim = d.limiting_frequency
    assert lim is None or (isinstance(lim, float) and f[0] <= lim <= f[-1])
    assert isinstance(d.ill_conditioned, bool)
    assert isinstance(d.flags, list)
    for fl in d.flags:
        assert fl.kind in FLAG_KINDS
        assert isinstance(fl.message, str) and fl.message
        assert fl.band is None or (
            isinstance(fl.band, tuple)
            and len(fl.band) == 2
            and all(isinstance(x, float) for x in fl.band)
            and f[0] <= fl.band[0] <= fl.band[1]
        )
        assert isinstance(fl.dofs, tuple) and all(type(i) is int and 0 <= i < n for i in fl.dofs)


@pytest.mark.parametrize("noise", [1e-4, "array", None])
def test_diagnose_fields_and_shapes(noise):
    nz = bd.noise_std(H4, 1e-4) if noise == "array" else noise
    Hn = bd.add_noise(H4, bd.noise_std(H4, 1e-4), seed=2)
    d = bd.diagnose(Hn, F4, noise=nz)
    _check_diagnosis(d, Hn, F4)
    assert d.noise_floor is not None  # given, or estimated from 40 lines
    # ill_conditioned means: σ_min below the floor somewhere
    assert d.ill_conditioned == bool(np.any(d.singular_values[:, -1] < d.noise_floor))


def test_diagnose_without_enough_lines_has_no_noise_floor():
    d = bd.diagnose(H4[:10], F4[:10])
    _check_diagnosis(d, H4[:10], F4[:10])
    assert d.noise_floor is None and d.ill_conditioned is False


@pytest.mark.parametrize("kind", ["mobility", "accelerance"])
def test_diagnose_works_on_the_receptance_of_any_kind(kind):
    p = {"mobility": 1, "accelerance": 2}[kind]
    conv = ((2j * np.pi * F4) ** p)[:, None, None]
    d = bd.diagnose(H4 * conv, F4, kind=kind, noise=1e-4 * np.abs(H4 * conv))
    ref = bd.diagnose(H4, F4, noise=1e-4)
    _check_diagnosis(d, H4, F4)
    np.testing.assert_allclose(d.singular_values, ref.singular_values, rtol=1e-10)
    # the same relative noise in any units is the same noise on the receptance
    np.testing.assert_allclose(d.noise_floor, ref.noise_floor, rtol=1e-10)


def test_diagnose_flags_a_conjugated_receptance():
    with pytest.warns(bd.ConventionWarning, match="conjugated"):
        d = bd.diagnose(np.conj(H4), F4, noise=1e-4)
    assert "conjugated" in {fl.kind for fl in d.flags}
    assert "conjugated" not in {fl.kind for fl in bd.diagnose(H4, F4, noise=1e-4).flags}


# --- advise_dofs -------------------------------------------------------------------------------
def test_advise_dofs_fields_and_ranking():
    n = H4.shape[1]
    adv = bd.advise_dofs(H4, F4, noise=1e-4, top=3)
    assert isinstance(adv, bd.Advice)
    assert isinstance(adv.ranking, list) and adv.ranking
    for c in adv.ranking:
        assert isinstance(c, bd.Candidate)
        assert isinstance(c.dofs, tuple) and all(type(i) is int and 0 <= i < n for i in c.dofs)
        assert len(set(c.dofs)) == len(c.dofs)
        assert isinstance(c.predicted_error, float) and c.predicted_error > 0
        assert c.limiting_frequency is None or isinstance(c.limiting_frequency, float)
    # best first: every candidate's predicted error is no smaller than the best's, among
    # those complete in the band (the contract ranks by predicted error)
    complete = [c.predicted_error for c in adv.ranking if c.complete_in_band]
    assert complete == sorted(complete)
    for size in range(2, n + 1):
        b = adv.best(size)
        assert isinstance(b, bd.Candidate) and len(b.dofs) == size
        assert b == next(c for c in adv.ranking if len(c.dofs) == size)
    assert adv.best(n).dofs == tuple(range(n))
    with pytest.raises(ValueError, match="size"):
        adv.best(n + 1)
    with pytest.raises(ValueError, match="size"):
        adv.best(1)


def test_advise_dofs_sizes_band_and_top_are_honoured():
    adv = bd.advise_dofs(H4, F4, noise=1e-4, sizes=[3], band=(5.0, 60.0), top=2)
    assert {len(c.dofs) for c in adv.ranking} == {3} and len(adv.ranking) == 2
    assert adv.band == (5.0, 60.0)
    # all 4 subsets of size 3 when top exceeds their number
    assert len(bd.advise_dofs(H4, F4, noise=1e-4, sizes=3, top=10).ranking) == 4


# --- boundary robustness ----------------------------------------------------------------------
_NAN = H4.copy()
_NAN[3, 1, 2] = np.nan
_INF = H4.copy()
_INF[5, 0, 0] = np.inf
_SING = H4.copy()
_SING[7, :, 1] = _SING[7, :, 0]  # two equal columns: singular at one line
_X = np.random.default_rng(0).standard_normal((2, 128, 1))
_MC = {"level": 1e-3, "n_real": 4}

# (function, args, kwargs, argument the message must name)
BAD = [
    # dsm
    (bd.dsm, (H4[0], F4), {}, "H"),
    (bd.dsm, (H4[:, :3, :], F4), {}, "H"),
    (bd.dsm, (_NAN, F4), {}, "H"),
    (bd.dsm, (_INF, F4), {}, "H"),
    (bd.dsm, (H4.real, F4), {}, "H"),
    (bd.dsm, (H4.astype(object), F4), {}, "H"),
    (bd.dsm, ("abc", F4), {}, "H"),
    (bd.dsm, (H4, F4[:-1]), {}, "freqs"),
    (bd.dsm, (H4, F4[::-1]), {}, "freqs"),
    (bd.dsm, (H4, F4 - F4[0]), {}, "freqs"),
    (bd.dsm, (H4, -F4), {}, "freqs"),
    (bd.dsm, (H4, F4.reshape(8, 5)), {}, "freqs"),
    (bd.dsm, (H4, np.where(F4 > 50, np.nan, F4)), {}, "freqs"),
    (bd.dsm, (H4, F4 + 1j), {}, "freqs"),
    (bd.dsm, (H4, ["a"] * F4.size), {}, "freqs"),
    (bd.dsm, (_SING, F4), {}, "H"),
    (bd.dsm, (H4, F4), {"kind": "displacement"}, "kind"),
    (bd.dsm, (H4, F4), {"kind": None}, "kind"),
    (bd.dsm, (H4, F4), {"damping": "coulomb"}, "damping"),
    (bd.dsm, (H4, F4), {"damping": "poly"}, "order"),
    (bd.dsm, (H4, F4), {"damping": "poly", "order": -1}, "order"),
    (bd.dsm, (H4, F4), {"damping": "poly", "order": 1.5}, "order"),
    (bd.dsm, (H4, F4), {"order": 2}, "order"),
    (bd.dsm, (H4[:1], F4[:1]), {}, "freqs"),
    # identify (rejected before any sampling)
    (bd.identify, (H4[0], F4), {}, "H"),
    (bd.identify, (H4[:, :3, :], F4), {}, "H"),
    (bd.identify, (_NAN, F4), {}, "H"),
    (bd.identify, (H4.real, F4), {}, "H"),
    (bd.identify, (H4, F4[:-1]), {}, "freqs"),
    (bd.identify, (H4, F4[::-1]), {}, "freqs"),
    (bd.identify, (H4, -F4), {}, "freqs"),
    (bd.identify, (_SING, F4), {}, "H"),
    (bd.identify, (H4, F4), {"kind": "force"}, "kind"),
    (bd.identify, (H4, F4), {"model": "coulomb"}, "model"),
    (bd.identify, (H4, F4), {"likelihood": "laplace"}, "likelihood"),
    (bd.identify, (H4, F4), {"model": "poly"}, "order"),
    (bd.identify, (H4, F4), {"seed": "one"}, "seed"),
    (bd.identify, (H4, F4), {"seed": 1.5}, "seed"),
    (bd.identify, (H4, F4), {"seed": -3}, "seed"),
    (bd.identify, (H4, F4), {"noise": -1.0}, "noise"),
    (bd.identify, (H4, F4), {"noise": np.nan}, "noise"),
    (bd.identify, (H4, F4), {"noise": "1%"}, "noise"),
    (bd.identify, (H4, F4), {"noise": np.ones(3)}, "noise"),
    (bd.identify, (H4, F4), {"noise": 1j * np.ones(H4.shape)}, "noise"),
    (bd.identify, (H4, F4), {"noise": 0.0 * np.abs(H4)}, "noise"),
    (bd.identify, (H4, F4), {"n_walkers": 3}, "n_walkers"),
    (bd.identify, (H4, F4), {"walkers": 32}, "sampler"),
    (bd.identify, (H4, F4), {"progress": "yes"}, "progress"),
    # noise_std / add_noise
    (bd.noise_std, (H4[0], 1e-3), {}, "H"),
    (bd.noise_std, (_NAN, 1e-3), {}, "H"),
    (bd.noise_std, (H4.real, 1e-3), {}, "H"),
    (bd.noise_std, (H4, -1e-3), {}, "level"),
    (bd.noise_std, (H4, np.inf), {}, "level"),
    (bd.noise_std, (H4, "1%"), {}, "level"),
    (bd.noise_std, (H4, True), {}, "level"),
    (bd.noise_std, (H4, 1e-3), {"reading": "peak"}, "reading"),
    (bd.noise_std, (H4, np.ones(3)), {"reading": "absolute"}, "level"),
    (bd.add_noise, (H4, -1.0), {}, "std"),
    (bd.add_noise, (H4, np.ones(3)), {}, "std"),
    (bd.add_noise, (H4, 1j), {}, "std"),
    (bd.add_noise, (H4, np.nan), {}, "std"),
    (bd.add_noise, (H4[0], 1.0), {}, "H"),
    (bd.add_noise, (H4, 1.0), {"seed": "x"}, "seed"),
    (bd.add_noise, (H4, 1.0), {"seed": 2.0}, "seed"),
    (bd.add_noise, (H4, 1.0), {"size": 0}, "size"),
    (bd.add_noise, (H4, 1.0), {"size": 2.5}, "size"),
    # monte_carlo
    (bd.monte_carlo, (H4[0], F4), _MC, "H"),
    (bd.monte_carlo, (H4, F4[:-1]), _MC, "freqs"),
    (bd.monte_carlo, (H4, F4[::-1]), _MC, "freqs"),
    (bd.monte_carlo, (_NAN, F4), _MC, "H"),
    (bd.monte_carlo, (H4.real, F4), _MC, "H"),
    (bd.monte_carlo, (_SING, F4), _MC, "H"),
    (bd.monte_carlo, (H4, F4), {**_MC, "kind": "strain"}, "kind"),
    (bd.monte_carlo, (H4, F4), {**_MC, "damping": "coulomb"}, "damping"),
    (bd.monte_carlo, (H4, F4), {**_MC, "reading": "peak"}, "reading"),
    (bd.monte_carlo, (H4, F4), {**_MC, "level": -1.0}, "level"),
    (bd.monte_carlo, (H4, F4), {**_MC, "n_real": 0}, "n_real"),
    (bd.monte_carlo, (H4, F4), {**_MC, "seed": "x"}, "seed"),
    (bd.monte_carlo, (H4, F4), {**_MC, "perturb": 3}, "perturb"),
    (bd.monte_carlo, (H4, F4), {**_MC, "workers": 0}, "workers"),
    (bd.monte_carlo, (H4, F4), {**_MC, "perturb": lambda h, g: h[:, :-1]}, "perturb"),
    # estimate_frf
    (bd.estimate_frf, (_X[0], _X, 100.0), {}, "forces"),
    (bd.estimate_frf, (_X, _X[0], 100.0), {}, "responses"),
    (bd.estimate_frf, (_X, _X[:, :100], 100.0), {}, "responses"),
    (bd.estimate_frf, (_X, _X[:1], 100.0), {}, "responses"),
    (bd.estimate_frf, (_X * np.nan, _X, 100.0), {}, "forces"),
    (bd.estimate_frf, (_X, _X + np.inf, 100.0), {}, "responses"),
    (bd.estimate_frf, (_X + 1j, _X, 100.0), {}, "forces"),
    (bd.estimate_frf, (_X, _X, 0.0), {}, "fs"),
    (bd.estimate_frf, (_X, _X, "fast"), {}, "fs"),
    (bd.estimate_frf, (_X, _X, 100.0), {"method": "H3"}, "method"),
    (bd.estimate_frf, (_X, _X, 100.0), {"window": "kaiser"}, "window"),
    (bd.estimate_frf, (_X, _X, 100.0), {"window": 3}, "window"),
    (bd.estimate_frf, (_X, _X, 100.0), {"nperseg": 1}, "nperseg"),
    (bd.estimate_frf, (_X, _X, 100.0), {"nperseg": 1000}, "nperseg"),
    (bd.estimate_frf, (_X, _X, 100.0), {"overlap": 1.0}, "overlap"),
    (bd.estimate_frf, (_X, _X, 100.0), {"overlap": "half"}, "overlap"),
    (bd.estimate_frf, (np.zeros_like(_X), _X, 100.0), {}, "forces"),
    # diagnose
    (bd.diagnose, (H4[0], F4), {}, "H"),
    (bd.diagnose, (H4[:, :3, :], F4), {}, "H"),
    (bd.diagnose, (_NAN, F4), {}, "H"),
    (bd.diagnose, (_INF, F4), {}, "H"),
    (bd.diagnose, (H4.real, F4), {}, "H"),
    (bd.diagnose, ("abc", F4), {}, "H"),
    (bd.diagnose, (0 * H4, F4), {}, "H"),
    (bd.diagnose, (H4, F4[:-1]), {}, "freqs"),
    (bd.diagnose, (H4, F4[::-1]), {}, "freqs"),
    (bd.diagnose, (H4, F4 - F4[0]), {}, "freqs"),
    (bd.diagnose, (H4, F4.reshape(8, 5)), {}, "freqs"),
    (bd.diagnose, (H4, F4 + 1j), {}, "freqs"),
    (bd.diagnose, (H4, F4), {"kind": "displacement"}, "kind"),
    (bd.diagnose, (H4, F4), {"kind": None}, "kind"),
    (bd.diagnose, (H4, F4), {"noise": -1.0}, "noise"),
    (bd.diagnose, (H4, F4), {"noise": np.nan}, "noise"),
    (bd.diagnose, (H4, F4), {"noise": "1%"}, "noise"),
    (bd.diagnose, (H4, F4), {"noise": True}, "noise"),
    (bd.diagnose, (H4, F4), {"noise": np.ones(3)}, "noise"),
    (bd.diagnose, (H4, F4), {"noise": 1j * np.ones(H4.shape)}, "noise"),
    (bd.diagnose, (H4, F4), {"noise": 0.0 * np.abs(H4)}, "noise"),
    # advise_dofs
    (bd.advise_dofs, (H4[0], F4), {}, "H"),
    (bd.advise_dofs, (H4[:, :3, :], F4), {}, "H"),
    (bd.advise_dofs, (_NAN, F4), {}, "H"),
    (bd.advise_dofs, (H4.real, F4), {}, "H"),
    (bd.advise_dofs, (H4, F4[:-1]), {}, "freqs"),
    (bd.advise_dofs, (H4, F4[::-1]), {}, "freqs"),
    (bd.advise_dofs, (H4, -F4), {}, "freqs"),
    (bd.advise_dofs, (H4, F4), {"kind": "strain"}, "kind"),
    (bd.advise_dofs, (H4, F4), {"noise": -1.0}, "noise"),
    (bd.advise_dofs, (H4, F4), {"noise": "1%"}, "noise"),
    (bd.advise_dofs, (H4, F4), {"noise": np.ones(3)}, "noise"),
    (bd.advise_dofs, (H4[:8], F4[:8]), {}, "noise"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "sizes": 0}, "sizes"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "sizes": [0, 2]}, "sizes"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "sizes": [5]}, "sizes"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "sizes": [2.5]}, "sizes"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "sizes": 2.0}, "sizes"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "sizes": [True]}, "sizes"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "sizes": "23"}, "sizes"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "sizes": []}, "sizes"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "band": (60.0, 10.0)}, "band"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "band": (200.0, 300.0)}, "band"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "band": (0.01, 0.5)}, "band"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "band": (10.0, np.nan)}, "band"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "band": (10.0,)}, "band"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "band": 10.0}, "band"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "band": ("a", "b")}, "band"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "top": 0}, "top"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "top": 2.5}, "top"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "top": "3"}, "top"),
    (bd.advise_dofs, (H4, F4), {"noise": 1e-4, "top": True}, "top"),
    # io readers
    (bd.io.read, ([],), {}, "paths"),
    (bd.io.read, (42,), {}, "paths"),
    (bd.io.read, ("/nonexistent/file.uff",), {}, "path"),
    (bd.io.read_testlab, ("/nonexistent/file.txt",), {}, "path"),
    (bd.io.read_uff, ("/nonexistent/file.uff",), {}, "path"),
    (bd.io.read_netcdf, ("/nonexistent/file.nc",), {}, "path"),
    (bd.io.read_testlab, (42,), {}, "path"),
    (bd.io.read_uff, (None,), {}, "path"),
    (bd.io.read_netcdf, (3.5,), {}, "path"),
]


def _id(case):
    fn, args, kwargs, arg = case
    return f"{fn.__name__}-{arg}-{','.join(kwargs) or 'args'}"


@pytest.mark.parametrize("case", BAD, ids=[f"{i}-{_id(c)}" for i, c in enumerate(BAD)])
def test_bad_input_raises_value_or_type_error_naming_the_argument(case):
    fn, args, kwargs, arg = case
    with pytest.raises((ValueError, TypeError)) as info:
        fn(*args, **kwargs)
    err = info.value
    assert not isinstance(err, (np.linalg.LinAlgError, IndexError, KeyError, AssertionError))
    assert arg in str(err), f"{type(err).__name__}: {err}"


@pytest.mark.parametrize("reader", ["read", "read_testlab", "read_uff", "read_netcdf"])
def test_readers_reject_a_file_of_garbage(reader, tmp_path):
    ext = {"read": ".txt", "read_testlab": ".txt", "read_uff": ".uff", "read_netcdf": ".nc"}
    path = tmp_path / f"garbage{ext[reader]}"
    path.write_bytes(b"\x00\x01 not an FRF file \xff\n" * 20)
    with pytest.raises((ValueError, TypeError)) as info:
        getattr(bd.io, reader)(path)
    assert not isinstance(info.value, (np.linalg.LinAlgError, IndexError, KeyError))
    assert "path" in str(info.value) or str(path) in str(info.value) or "garbage" in str(info.value)


def test_reader_rejects_an_unknown_kind_before_reading(tmp_path):
    path = tmp_path / "empty.uff"
    path.write_text("")
    with pytest.raises(ValueError, match="kind must be one of"):
        bd.io.read(path, kind="strain")
    with pytest.raises(ValueError, match="directions must be one of"):
        bd.io.read_testlab(path, directions="local")
    with pytest.raises(ValueError, match="directions must be one of"):
        bd.io.read(path, directions="local")


def test_identification_and_load_reject_bad_arguments(ident, tmp_path):
    for call, arg in [
        (lambda: ident.draws("X"), "name"),
        (lambda: ident.mean(3), "name"),
        (lambda: ident.interval("C", prob=1.5), "prob"),
        (lambda: ident.interval("C", prob="wide"), "prob"),
        (lambda: ident.L(F[::-1]), "freqs"),
        (lambda: bd.load(42), "path"),
        (lambda: bd.load(tmp_path / "missing.nc"), "path"),
    ]:
        with pytest.raises((ValueError, TypeError), match=arg):
            call()
    garbage = tmp_path / "garbage.nc"
    garbage.write_bytes(b"not a netCDF file" * 10)
    with pytest.raises(ValueError, match="path"):
        bd.load(garbage)
