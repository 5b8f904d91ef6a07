"""Noise models and the Monte Carlo driver: definitions, statistics, determinism, propagation.

Tolerances of the statistical checks are derived in the comments: a sample variance of N
independent Gaussian values has relative standard deviation sqrt(2/N) (chi-square with N
degrees of freedom when the mean is known, N − 1 when it is estimated), a sample standard
deviation half of that, and a checked maximum over K entries uses a bound of z standard
errors with K·P(|Z| > z) well below 1e-2.
"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import noise as noise_mod

SYS = bd.seed_4dof()
F = np.linspace(0.5, 120.0, 240)
H = SYS.frf(F)
F60 = np.linspace(1.0, 110.0, 60)
H60 = SYS.frf(F60)


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


# --------------------------------------------------------------------------- definitions
def test_noise_std_readings_are_their_definitions():
    np.testing.assert_array_equal(bd.noise_std(H, 1e-3), 1e-3 * np.abs(H))
    np.testing.assert_array_equal(bd.noise_std(H, 1e-3, reading="line"), 1e-3 * np.abs(H))
    peak = np.abs(H).max(axis=0)  # per element, over the band
    rng_std = bd.noise_std(H, 1e-3, reading="range")
    assert rng_std.shape == H.shape
    np.testing.assert_array_equal(rng_std, np.broadcast_to(1e-3 * peak, H.shape))
    np.testing.assert_array_equal(
        bd.noise_std(H, 1e-3, reading="global"), np.full(H.shape, 1e-3 * np.abs(H).max())
    )
    np.testing.assert_array_equal(bd.noise_std(H, 2e-7, reading="absolute"), np.full(H.shape, 2e-7))
    per_line = np.linspace(1e-8, 2e-8, F.size)[:, None, None]
    np.testing.assert_array_equal(
        bd.noise_std(H, per_line, reading="absolute"), np.broadcast_to(per_line, H.shape)
    )
    # "range" is never below "line" (the peak bounds every line)
    assert np.all(rng_std >= bd.noise_std(H, 1e-3))


@pytest.mark.parametrize("reading", ["line", "range", "global", "absolute"])
def test_add_noise_statistics(reading):
    # N realisations of each of K = 60·16 complex elements. The real and imaginary parts of
    # the noise are N(0, σ²/2), so the mean of squares over N has relative standard
    # deviation sqrt(2/N) = 2.2 % for N = 4000: per element and part (2K = 1920 checks)
    # a 5-sigma bound (1920·5.7e-7 ≈ 1e-3 false alarms) is 11.2 %; pooled over all 2K
    # values the mean ratio has sd sqrt(2/N)/sqrt(2K) = 0.051 %, bound 5σ = 0.26 %.
    n = 4000
    level = 1e-3 if reading != "absolute" else 1e-9
    sd = bd.noise_std(H60, level, reading=reading)
    E = bd.add_noise(H60, sd, seed=7, size=n) - H60
    half_var = sd**2 / 2
    r_re = np.mean(E.real**2, axis=0) / half_var
    r_im = np.mean(E.imag**2, axis=0) / half_var
    se = np.sqrt(2 / n)
    assert np.max(np.abs(r_re - 1)) < 5 * se and np.max(np.abs(r_im - 1)) < 5 * se
    pooled = np.concatenate([r_re.ravel(), r_im.ravel()])
    assert abs(pooled.mean() - 1) < 5 * se / np.sqrt(pooled.size)
    # complex std: E|δ|² = σ², i.e. the two parts add up
    assert abs(np.mean(np.abs(E) ** 2 / sd**2) - 1) < 5 * se / np.sqrt(pooled.size)
    # real and imaginary parts uncorrelated: E[xy]/(σ²/2) has sd 1/sqrt(N) per element,
    # pooled over K elements 1/sqrt(N K)
    corr = np.mean(E.real * E.imag, axis=0) / half_var
    assert abs(corr.mean()) < 5 / np.sqrt(n * corr.size)
    assert np.max(np.abs(corr)) < 5 / np.sqrt(n)
    # zero mean: sd of the mean of N values is sqrt(σ²/2 / N) per part
    assert np.max(np.abs(E.real.mean(axis=0)) / np.sqrt(half_var / n)) < 5.0


def test_add_noise_shapes_seeding_and_zero():
    one = bd.add_noise(H60, 1e-9, seed=3)
    assert one.shape == H60.shape and one.dtype == np.complex128
    many = bd.add_noise(H60, 1e-9, seed=3, size=5)
    assert many.shape == (5, *H60.shape)
    np.testing.assert_array_equal(many, bd.add_noise(H60, 1e-9, seed=3, size=5))
    np.testing.assert_array_equal(many, bd.add_noise(H60, 1e-9, seed=np.random.default_rng(3), size=5))
    assert not np.array_equal(many, bd.add_noise(H60, 1e-9, seed=4, size=5))
    np.testing.assert_array_equal(bd.add_noise(H60, 0.0, seed=1), H60)
    # the input is not modified
    H_copy = H60.copy()
    bd.add_noise(H60, 1e-3, seed=1)
    np.testing.assert_array_equal(H60, H_copy)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"level": 1e-3, "reading": "dynamic"}, ValueError, "reading must be one of"),
        ({"level": -1e-3}, ValueError, "level must be finite and >= 0"),
        ({"level": np.nan}, ValueError, "level must be finite"),
        ({"level": True}, TypeError, "level must be a float"),
        ({"level": "1%"}, TypeError, "level must be a float"),
        ({"level": np.ones(3), "reading": "line"}, TypeError, "level must be a float"),
        ({"level": np.ones(7), "reading": "absolute"}, ValueError, "level must broadcast"),
        ({"level": -np.ones(4), "reading": "absolute"}, ValueError, "level must be finite and >= 0"),
    ],
)
def test_noise_std_rejects(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        bd.noise_std(H60, **kwargs)


@pytest.mark.parametrize(
    ("args", "kwargs", "exc", "match"),
    [
        ((H60.real, 1e-3), {}, TypeError, "H must be complex"),
        ((H60[0], 1e-3), {}, ValueError, "H must have shape"),
        ((H60, -1.0), {}, ValueError, "std must be finite and >= 0"),
        ((H60, np.inf), {}, ValueError, "std must be finite"),
        ((H60, 1e-3 + 0j), {}, TypeError, "std must be a real array"),
        ((H60, np.ones(5)), {}, ValueError, "std must broadcast"),
        ((H60, 1e-3), {"size": 0}, ValueError, "size must be an int >= 1"),
        ((H60, 1e-3), {"size": 2.5}, ValueError, "size must be an int"),
        ((H60, 1e-3), {"seed": "abc"}, TypeError, "seed must be an int"),
        ((H60, 1e-3), {"seed": -1}, ValueError, "seed must be a non-negative int"),
    ],
)
def test_add_noise_rejects(args, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        bd.add_noise(*args, **kwargs)


_POOL = ThreadPoolExecutor(max_workers=1)  # never given work: the checks come first


def _bad_shape(batch, rng):
    return batch[:, :-1]


def _real_out(batch, rng):
    return batch.real


def _nan_out(batch, rng):
    return batch * np.nan


@pytest.mark.parametrize(
    ("args", "kwargs", "exc", "match"),
    [
        ((H60[:, :3, :], F60), {}, ValueError, "H must be square"),
        ((H60, F60[:-1]), {}, ValueError, "freqs must have one value per"),
        ((H60, F60[::-1]), {}, ValueError, "freqs must be strictly increasing"),
        ((H60.real, F60), {}, TypeError, "H must be complex"),
        ((H60, F60), {"n_real": 0}, ValueError, "n_real must be an int >= 1"),
        ((H60, F60), {"kind": "velocity"}, ValueError, "kind must be one of"),
        ((H60, F60), {"damping": "coulomb"}, ValueError, "damping must be one of"),
        ((H60, F60), {"order": 2}, ValueError, "order is only used"),
        ((H60, F60), {"damping": "poly"}, ValueError, "order must be a non-negative int"),
        ((H60, F60), {"reading": "peak"}, ValueError, "reading must be one of"),
        ((H60, F60), {"level": -0.1}, ValueError, "level must be finite and >= 0"),
        ((H60, F60), {"seed": 1.5}, TypeError, "seed must be an int"),
        ((H60, F60), {"workers": 0}, ValueError, "workers must be an int >= 1"),
        ((H60, F60), {"executor": 2}, TypeError, "executor must be None, a concurrent"),
        ((H60, F60), {"executor": _POOL, "workers": 2}, ValueError, "workers must be None when"),
        ((H60, F60), {"perturb": "leakage"}, TypeError, "perturb must be a callable"),
        ((H60, F60), {"perturb": _bad_shape}, ValueError, "perturb must return an array of shape"),
        ((H60, F60), {"perturb": _real_out}, ValueError, "perturb must return a finite complex"),
        ((H60, F60), {"perturb": _nan_out}, ValueError, "perturb must return a finite complex"),
        ((H60[:1], F60[:1]), {}, ValueError, "needs at least"),
    ],
)
def test_monte_carlo_rejects(args, kwargs, exc, match):
    kw = {"level": 1e-4, "n_real": 8, "seed": 0} | kwargs
    with pytest.raises(exc, match=match):
        bd.monte_carlo(*args, **kw)


def test_perturb_error_from_worker_threads(monkeypatch):
    monkeypatch.setattr(noise_mod, "_CHUNK_ELEMENTS", 1)  # 4 chunks over 2 threads
    with pytest.raises(ValueError, match="perturb must return an array of shape"):
        bd.monte_carlo(H60, F60, level=1e-4, n_real=128, seed=0, workers=2, perturb=_bad_shape)


def test_monte_carlo_rejects_singular_line():
    Hs = H60.copy()
    Hs[7, :, 1] = Hs[7, :, 0]
    with pytest.raises(ValueError, match=r"H is singular .* line 7"):
        bd.monte_carlo(Hs, F60, level=1e-4, n_real=4, seed=0)


def test_result_accessors_reject():
    r = bd.monte_carlo(H60, F60, level=1e-4, n_real=8, seed=0)
    with pytest.raises(ValueError, match="D was not identified"):
        r.mean("D")
    with pytest.raises(ValueError, match="name must be one of"):
        r.std("L")
    with pytest.raises(ValueError, match="prob must be in"):
        r.interval("C", prob=1.5)


# --------------------------------------------------------------------------- pipeline
@pytest.mark.parametrize("kind", ["receptance", "mobility", "accelerance"])
@pytest.mark.parametrize(
    ("damping", "order"),
    [("viscous", None), ("viscous+structural", None), ("structural", None), ("poly", 1)],
)
def test_zero_noise_is_the_deterministic_pipeline(kind, damping, order):
    # level 0: every realisation is the noise-free dsm() result (itself exact to 1e-8).
    s = bd.System(SYS.M, SYS.K, SYS.C, 0.01 * SYS.K)
    Hk = s.frf(F60, kind)
    ref = bd.dsm(Hk, F60, kind=kind, damping=damping, order=order)
    r = bd.monte_carlo(Hk, F60, level=0.0, n_real=40, seed=1, kind=kind, damping=damping, order=order)
    assert r.n_real == 40
    for name in ("C", "D", "coef", "K", "M"):
        want = getattr(ref, name)
        got = getattr(r, name)
        if want is None:
            assert got is None
            continue
        assert got.shape == (40, *want.shape)
        # round-off only: the same projection, rounded in another order
        assert max(rel(g, want) for g in got) < 1e-12
    np.testing.assert_allclose(r.L_mean, ref.L, rtol=1e-12, atol=1e-12 * np.abs(ref.L).max())
    assert np.all(r.L_std <= 1e-12 * np.abs(ref.L).max())  # round-off of the inversions
    np.testing.assert_allclose(
        r.L_quantiles, np.broadcast_to(ref.L, (3, *ref.L.shape)), atol=1e-12 * np.abs(ref.L).max()
    )


@pytest.mark.parametrize("kind", ["receptance", "accelerance"])
def test_each_realisation_is_dsm_of_its_perturbed_frf(kind):
    # With level 0 the realisations are exactly perturb's outputs: record them (one
    # worker, so the calls are sequential) and run dsm() on each.
    Hk = SYS.frf(F60, kind)
    seen = []

    def jitter(batch, rng):
        out = batch * (1 + 1e-3 * rng.standard_normal(batch.shape))
        seen.append(out)
        return out

    r = bd.monte_carlo(Hk, F60, level=0.0, n_real=70, seed=2, kind=kind, perturb=jitter, workers=1)
    batch = np.concatenate(seen)
    assert batch.shape == (70, *Hk.shape) and len(seen) == 3  # groups of 32, 32, 6
    for i in (0, 33, 69):
        ref = bd.dsm(batch[i], F60, kind=kind)
        assert rel(r.C[i], ref.C) < 1e-11 and rel(r.K[i], ref.K) < 1e-11
    assert "jitter" in r.noise


def test_seeding_is_bit_identical_and_chunk_independent(monkeypatch):
    kw = {"level": 1e-4, "n_real": 100, "reading": "range"}
    a = bd.monte_carlo(H60, F60, seed=5, workers=1, **kw)
    b = bd.monte_carlo(H60, F60, seed=5, workers=2, **kw)
    c = bd.monte_carlo(H60, F60, seed=np.random.default_rng(5), **kw)
    monkeypatch.setattr(noise_mod, "_CHUNK_ELEMENTS", 1)  # one group of 32 per chunk
    d = bd.monte_carlo(H60, F60, seed=5, workers=2, **kw)
    monkeypatch.setattr(noise_mod, "_CHUNK_ELEMENTS", 10**9)  # everything in one chunk
    e = bd.monte_carlo(H60, F60, seed=5, **kw)
    fields = ("C", "K", "M", "L_mean", "L_std", "L_quantiles")
    for other in (b, c, d, e):
        for name in fields:
            np.testing.assert_array_equal(getattr(a, name), getattr(other, name), err_msg=name)
    # a prefix of realisations does not depend on n_real
    p = bd.monte_carlo(H60, F60, seed=5, **(kw | {"n_real": 45}))
    np.testing.assert_array_equal(p.C, a.C[:45])
    assert not np.array_equal(a.C, bd.monte_carlo(H60, F60, seed=6, **kw).C)


def _jitter(batch, rng):  # module level: it pickles for a process executor
    return batch * (1 + 1e-3 * rng.standard_normal(batch.shape))


def test_an_executor_gives_the_serial_bits(monkeypatch):
    # Tasks are cut in a fixed number of groups (not per worker), and every group has its
    # own stream: 1 element per task forces one group per task, 4 tasks over 2 threads.
    kw = {"level": 1e-4, "n_real": 100, "reading": "range", "seed": 5, "perturb": _jitter}
    a = bd.monte_carlo(H60, F60, workers=1, **kw)
    monkeypatch.setattr(noise_mod, "_TASK_ELEMENTS", 1)
    with ThreadPoolExecutor(max_workers=2) as pool:
        b = bd.monte_carlo(H60, F60, executor=pool, **kw)
        with pytest.raises(ValueError, match="perturb must return an array of shape"):
            bd.monte_carlo(H60, F60, level=1e-4, n_real=128, seed=0, perturb=_bad_shape, executor=pool)
    monkeypatch.setattr(noise_mod, "_CHUNK_ELEMENTS", 10**9)  # one chunk per task
    monkeypatch.setattr(noise_mod, "_TASK_ELEMENTS", 10**9)  # one task
    with ThreadPoolExecutor(max_workers=2) as pool:
        c = bd.monte_carlo(H60, F60, executor=pool, **kw)
        monkeypatch.setattr(noise_mod, "_CHUNK_ELEMENTS", 1)  # one task of 4 chunks
        d = bd.monte_carlo(H60, F60, executor=pool, **kw)
    for other in (b, c, d):
        for name in ("C", "K", "M", "L_mean", "L_std", "L_quantiles"):
            np.testing.assert_array_equal(getattr(a, name), getattr(other, name), err_msg=name)


def test_identity_perturb_keeps_the_noise_stream():
    # The noise of realisation i does not depend on whether perturb is given: paired
    # comparisons with and without a systematic effect share their noise.
    kw = {"level": 1e-4, "n_real": 40, "seed": 9}
    a = bd.monte_carlo(H60, F60, **kw)
    b = bd.monte_carlo(H60, F60, perturb=lambda batch, rng: batch, **kw)
    np.testing.assert_array_equal(a.C, b.C)


def test_noise_is_added_in_kind_units():
    Ha = SYS.frf(F60, "accelerance")
    r = bd.monte_carlo(Ha, F60, level=1e-3, reading="range", kind="accelerance", n_real=4, seed=0)
    np.testing.assert_array_equal(r.noise_std, bd.noise_std(Ha, 1e-3, reading="range"))
    assert r.reading == "range" and "accelerance" in r.noise


# --------------------------------------------------------------------------- propagation
def _first_order_var(S, sd):
    """Per-line variance of Imag δS (= of Real δS) for δS = −S δH S, δH circular.

    δS_kl = −Σ_ij S_ki δH_ij S_jl with independent δH_ij of complex std σ_ij; for a fixed
    complex a, Imag(a δH) and Real(a δH) have variance |a|² σ²/2. Summing over (i, j):
    Var = ½ (|S|² σ² |S|²)_kl on every line.
    """
    A = np.abs(S) ** 2
    return 0.5 * A @ sd**2 @ A


def _nonlinearity(Hr, sd):
    """Relative size of the second-order terms: max over lines of ‖S δH‖ ≈ ‖σ‖_F / s_min(H).

    (S + δS) = S − S δH S + S δH S δH S − …, so the second-order term is smaller than the
    first by the factor ‖S δH‖₂ ≤ ‖S‖₂ ‖δH‖_F, whose typical size is ‖σ‖_F / s_min(H).
    """
    s_min = np.linalg.svd(Hr, compute_uv=False)[:, -1]
    return float(np.max(np.sqrt(np.sum(sd**2, axis=(1, 2))) / s_min))


@pytest.mark.parametrize("reading", ["line", "range", "global"])
def test_mc_std_matches_first_order_propagation(reading):
    # Tiny noise: the pipeline is linear in δH (second-order terms are of relative size
    # ‖S δH‖, asserted below to be < 1e-3, and added to each tolerance), so C, K and
    # every L(ω) are Gaussian with the first-order variances. Sample std of N = 2000
    # Gaussian values: relative sd 1/sqrt(2(N−1)) = 1.6 %; 16 elements of C (and of K): bound 5σ = 7.9 %
    # (16·5.7e-7 false alarms); 3840 entries of L_std: 5.5σ = 8.7 % (3840·3.8e-8).
    n_real, level = 2000, 1e-8
    sd = bd.noise_std(H, level, reading=reading)
    S = np.linalg.inv(H)
    var_line = _first_order_var(S, sd)  # (n_freq, n, n)
    w = 2 * np.pi * F
    x = w / np.sum(w**2)  # Eq. 4 projection row: C = Σ_f x_f L(ω_f)
    var_C = np.einsum("f,fij->ij", x**2, var_line)
    XKM = np.stack([np.ones_like(w), -(w**2)], axis=1)
    P_K = np.linalg.pinv(XKM)[0]  # Eq. 14: K = Σ_f P_f Real S(ω_f)
    var_K = np.einsum("f,fij->ij", P_K**2, var_line)

    nonlin = _nonlinearity(H, sd)
    assert nonlin < 1e-3  # precondition of the linearisation

    r = bd.monte_carlo(H, F, level=level, reading=reading, n_real=n_real, seed=11)
    se = 1 / np.sqrt(2 * (n_real - 1))
    ratio_C = r.std("C") / np.sqrt(var_C)
    assert np.max(np.abs(ratio_C - 1)) < 5 * se + nonlin
    ratio_K = r.std("K") / np.sqrt(var_K)
    assert np.max(np.abs(ratio_K - 1)) < 5 * se + nonlin
    ratio_L = r.L_std / np.sqrt(var_line)
    assert np.max(np.abs(ratio_L - 1)) < 5.5 * se + nonlin
    # mean: unbiased to first order; the sd of an MC mean is σ/sqrt(N) (5σ over 16)
    z = (r.mean("C") - SYS.C) / np.sqrt(var_C / n_real)
    assert np.max(np.abs(z)) < 5 + nonlin * np.sqrt(n_real)
    # quantiles of a Gaussian: mean ± 1.645σ; the sampling sd of a 5 % quantile from
    # n_q values is sqrt(p(1−p)/n_q)/φ(1.645) σ = 2.12σ/sqrt(n_q); 5.5 of them
    sig = np.sqrt(var_line)
    L_true = np.imag(S)
    tol_q = 5.5 * 2.12 / np.sqrt(r.n_quantile) + nonlin
    assert np.max(np.abs((r.L_quantiles[0] - L_true) / sig + 1.645)) < tol_q
    assert np.max(np.abs((r.L_quantiles[2] - L_true) / sig - 1.645)) < tol_q


def test_mc_std_scales_linearly_with_level():
    # Same seed: the standard-normal draws are identical at both levels, so
    # C(10a) − C_0 = 10 (C(a) − C_0) up to the second-order terms, of relative size
    # ‖S δH‖ at level 10a (checked below to be < 1e-3): the std ratio is 10 within that.
    a = 1e-8
    nonlin = _nonlinearity(H, bd.noise_std(H, 10 * a))
    assert nonlin < 1e-3
    lo = bd.monte_carlo(H, F, level=a, n_real=200, seed=4)
    hi = bd.monte_carlo(H, F, level=10 * a, n_real=200, seed=4)
    ratio = hi.std("C") / lo.std("C")
    assert np.max(np.abs(ratio / 10 - 1)) < 4 * nonlin
    ratio_L = hi.L_std / lo.L_std
    assert np.max(np.abs(ratio_L / 10 - 1)) < 4 * nonlin
