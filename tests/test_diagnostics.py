"""diagnose: noise floor and noise estimate against theory, each flag against a known cause."""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.diagnostics import FLAG_KINDS, estimate_noise, noise_floor
from bayesdsm.systems import random_system

F = np.linspace(0.5, 110.0, 240)
F_FINE = np.linspace(0.5, 110.0, 1000)


def cnoise(rng, shape):
    """Circular complex standard normal: E|e|^2 = 1, real and imaginary parts sd 1/sqrt(2)."""
    return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)


def noisy(H, r, rng):
    return H + r * np.abs(H) * cnoise(rng, H.shape)


def of_kind(d, kind):
    return [fl for fl in d.flags if fl.kind == kind]


# ----------------------------------------------------------------------------- basics


def test_fields_shapes_and_singular_values():
    s = bd.seed_4dof()
    H = s.frf(F)
    d = bd.diagnose(H, F, noise=1e-4)
    assert d.singular_values.shape == (F.size, 4) == d.dsm_singular_values.shape
    assert np.all(np.diff(d.singular_values, axis=1) <= 0)
    assert np.all(np.diff(d.dsm_singular_values, axis=1) <= 0)
    sv_S = np.linalg.svd(s.S(F), compute_uv=False)
    np.testing.assert_allclose(d.dsm_singular_values, sv_S, rtol=1e-9)
    np.testing.assert_allclose(d.condition, d.singular_values[:, 0] / d.singular_values[:, -1])
    assert d.noise_floor.shape == (F.size,)
    assert d.noise_level == 1e-4 and d.noise_model == "given"
    assert all(fl.kind in FLAG_KINDS for fl in d.flags)
    assert isinstance(d.report(), str)


@pytest.mark.parametrize("kind", ["mobility", "accelerance"])
def test_kind_is_converted_to_receptance(kind):
    s = bd.seed_4dof()
    d_r = bd.diagnose(s.frf(F), F, noise=1e-4)
    d_k = bd.diagnose(s.frf(F, kind), F, kind=kind, noise=1e-4)
    np.testing.assert_allclose(d_k.singular_values, d_r.singular_values, rtol=1e-10)
    np.testing.assert_allclose(d_k.noise_floor, d_r.noise_floor, rtol=1e-10)
    assert d_k.kinds() == d_r.kinds() == ()


def test_bad_input_is_rejected():
    H = bd.seed_4dof().frf(F)
    with pytest.raises(ValueError, match="kind"):
        bd.diagnose(H, F, kind="velocity")
    with pytest.raises(ValueError, match="noise"):
        bd.diagnose(H, F, noise=-1.0)
    with pytest.raises(ValueError, match="freqs"):
        bd.diagnose(H, F[:-1])
    with pytest.raises(TypeError, match="complex"):
        bd.diagnose(H.real, F)
    with pytest.raises(ValueError, match="zero"):
        bd.diagnose(np.zeros_like(H), F)
    with pytest.raises(ValueError, match="16"):
        estimate_noise(H[:10], F[:10])


# ----------------------------------------------------------------------------- noise


@pytest.mark.parametrize("n", [2, 4, 8, 12])
def test_noise_floor_brackets_the_spectral_norm_of_iid_noise(n, rng):
    # i.i.d. complex Gaussian E with E|e|^2 = s^2: E||E||_2 <= s(sqrt(n) + sqrt(n)) (Gordon),
    # and ||E||_2 >= max row norm ~ s sqrt(n): the mean lies in [floor/2, floor].
    s = 3.0
    floor = noise_floor(np.full((1, n, n), s))[0]
    assert floor == pytest.approx(2 * s * np.sqrt(n))
    norms = np.linalg.norm(s * cnoise(rng, (4000, n, n)), ord=2, axis=(1, 2))
    assert 0.5 * floor < norms.mean() <= floor


@pytest.mark.parametrize("r", [1e-3, 1e-4])
@pytest.mark.parametrize("system", ["seed4", "seed6"])
def test_noise_estimate_recovers_a_known_level(system, r, rng):
    # 1000 lines: >= 8 lines per half-power bandwidth, where the smooth FRF leaks < 1 % into
    # the 8th-order difference. The lower-quartile estimator of r^2 from N ~ 1.6e4-3.6e4
    # correlated samples has a relative sd of ~2 %, so r is within 6 % (> 3 sd).
    s = bd.seed_4dof() if system == "seed4" else bd.seed_6dof()
    H = noisy(s.frf(F_FINE), r, rng)
    est = estimate_noise(H, F_FINE)
    assert est.model == "relative" and est.level == pytest.approx(r, rel=0.06)
    np.testing.assert_allclose(est.std, est.level * np.abs(H))
    d = bd.diagnose(H, F_FINE)
    assert d.noise_model == "relative" and d.noise_level == pytest.approx(r, rel=0.06)


def test_noise_estimate_is_an_upper_bound_on_a_coarse_grid(rng):
    # 240 lines (2 per half-power bandwidth of the first mode): the smooth FRF adds to
    # the differences, so the estimate can only be biased up (to within its 2 % sd).
    r = 1e-4
    H = noisy(bd.seed_4dof().frf(F), r, rng)
    assert 0.95 * r < estimate_noise(H, F).level < 1.5 * r


def test_noise_estimate_does_not_depend_on_kind(rng):
    s = bd.seed_4dof()
    e = 1e-3 * cnoise(rng, (F_FINE.size, 4, 4))
    Hr = s.frf(F_FINE) * (1 + e)
    Ha = s.frf(F_FINE, "accelerance") * (1 + e)
    assert estimate_noise(Ha, F_FINE, kind="accelerance").level == pytest.approx(
        estimate_noise(Hr, F_FINE).level, rel=0.03
    )


@pytest.mark.parametrize("grid", [F, F_FINE])
@pytest.mark.parametrize("system", ["seed4", "seed6"])
def test_noise_estimate_recognises_absolute_noise(system, grid, rng):
    # "0.01 % of the dynamic range" per FRF: a constant sd per element. The absolute model
    # must be chosen, and each element's sd recovered: the lower-quartile estimate of σ²
    # from ~230 (coarse) to ~990 (fine) overlapping differences has a relative sd of
    # ~20-10 %, i.e. ~10-5 % on σ: every element within 35 % (> 3 sd over 16-36
    # elements), their median within 12 % (the coarse grid biases it up a little).
    s = bd.seed_4dof() if system == "seed4" else bd.seed_6dof()
    H = s.frf(grid)
    sd = 1e-4 * np.abs(H).max(axis=0, keepdims=True) * np.ones(H.shape)
    est = estimate_noise(H + sd * cnoise(rng, H.shape), grid)
    assert est.model == "absolute" and est.level is None
    assert est.quartile_ratio["relative"] > 2 * est.quartile_ratio["absolute"]
    ratio = est.std[0] / sd[0]
    assert np.all(np.abs(ratio - 1) < 0.35) and abs(np.median(ratio) - 1) < 0.12
    d = bd.diagnose(H + sd * cnoise(rng, H.shape), grid)
    assert d.noise_model == "absolute" and d.noise_level is None
    np.testing.assert_allclose(d.noise_floor, noise_floor(sd), rtol=0.2)


# ----------------------------------------------------------------------------- flags


@pytest.mark.parametrize("system,r", [("seed4", 1e-4), ("seed6", 1e-5)])
def test_clean_data_raise_no_flag(system, r, rng):
    s = bd.seed_4dof() if system == "seed4" else bd.seed_6dof()
    for noise in (None, r):
        d = bd.diagnose(noisy(s.frf(F), r, rng), F, noise=noise)
        assert d.flags == []
        assert not d.ill_conditioned and d.limiting_frequency is None


def _synthetic(sv):
    """Symmetric H = Q diag(sv e^{-jπ/4}) Qᵀ with a fixed orthogonal Q: passive sign."""
    Q, _ = np.linalg.qr(np.random.default_rng(7).standard_normal((4, 4)))
    return np.einsum("ia,ka,ja->kij", Q, sv * np.exp(-0.25j * np.pi), Q), Q


def test_below_noise_floor_band_and_dofs():
    # Singular values 1, 0.5, 0.2 and a smallest one at 1e-3 on 40-60 Hz, 0.1 elsewhere;
    # absolute noise sd 1e-3 gives the floor 2·1e-3·sqrt(4) = 4e-3 exactly.
    low = (F >= 40) & (F <= 60)
    sv = np.tile([1.0, 0.5, 0.2, 0.1], (F.size, 1))
    sv[low, 3] = 1e-3
    H, Q = _synthetic(sv)
    d = bd.diagnose(H, F, noise=np.full(H.shape, 1e-3))
    np.testing.assert_allclose(d.noise_floor, 4e-3)
    (fl,) = of_kind(d, "below_noise_floor")
    assert fl.band == (F[low][0], F[low][-1])
    w = Q[:, 3] ** 2  # the dofs of the lost singular direction
    assert set(fl.dofs) == set(np.flatnonzero(w >= 0.5 * w.max()))
    assert d.ill_conditioned
    assert "noise" in fl.message and "fewer dofs" in fl.message


def test_negative_damping_band_and_dof():
    # Leakage-like bias: L_22 = ω c − a bump making it negative on ~30-40 Hz only.
    s = bd.seed_4dof()
    w = 2 * np.pi * F
    bump = 3.0 * s.C[2, 2] * w * np.exp(-0.5 * ((F - 35.0) / 3.0) ** 2)
    S = s.S(F)
    S[:, 2, 2] -= 1j * bump
    H = np.linalg.inv(S)
    truth = (w * s.C[2, 2] - bump) < 0
    d = bd.diagnose(H, F, noise=1e-6)
    (fl,) = of_kind(d, "negative_damping")
    assert fl.dofs == (2,)
    assert fl.band == (F[truth][0], F[truth][-1])
    assert "leakage" in fl.message


def test_negative_damping_from_simulated_leakage():
    # The seed's Sec. 2.3.1 procedure: an impulse test of the 4-dof chain simulated on a
    # long record (4096 samples at 512 Hz, where the response has decayed), then the
    # record cut to 800 samples (1.6 s; the 17.5 Hz mode with 2 % damping decays by
    # exp(-2π·17.5·0.02·1.6) = 0.03 only): H1 of the cut record carries leakage.
    fs, n_long, n_cut = 512.0, 4096, 800
    s = bd.seed_4dof()
    f_long = np.fft.rfftfreq(n_long, 1 / fs)[1:]
    x = np.fft.irfft(np.concatenate([np.zeros((1, 4, 4)), s.frf(f_long)]), n=n_long, axis=0)
    f_cut = np.fft.rfftfreq(n_cut, 1 / fs)[1:]
    keep = f_cut <= 120.0
    H = np.fft.rfft(x[:n_cut], axis=0)[1:][keep]  # the unit impulse at t = 0 is inside
    d = bd.diagnose(H, f_cut[keep], noise=1e-4)
    neg = of_kind(d, "negative_damping")
    assert neg and max(fl.band[1] - fl.band[0] for fl in neg) > 30.0  # a wide band
    assert "conjugated" not in d.kinds()
    # without the cut, no leakage and no flag
    H_long = np.fft.rfft(x, axis=0)[1:][f_long <= 120.0]
    assert "negative_damping" not in bd.diagnose(H_long, f_long[f_long <= 120.0], noise=1e-4).kinds()


@pytest.mark.parametrize("gain", [1.05, -1.0])
def test_non_reciprocal_channel_is_named(gain, rng):
    # A gain error on response channel 2 scales row 2: pairs (2, j) lose symmetry.
    H = noisy(bd.seed_4dof().frf(F), 1e-4, rng)
    H[:, 2, :] *= gain
    for noise in (None, 1e-4):
        d = bd.diagnose(H, F, noise=noise)
        (fl,) = of_kind(d, "non_reciprocal")
        assert fl.dofs == (2,) and fl.band is None
        assert f"{gain:.3g} times" in fl.message and "delayed" not in fl.message


def test_channel_delay_is_named(rng):
    # A 1 ms delay on channel 3: row 3 = exp(-j 2π f τ) × column 3 (0.69 rad at 110 Hz).
    H = noisy(bd.seed_4dof().frf(F), 1e-4, rng)
    H[:, 3, :] *= np.exp(-2j * np.pi * F * 1e-3)[:, None]
    (fl,) = of_kind(bd.diagnose(H, F), "non_reciprocal")
    assert fl.dofs == (3,)
    assert "1 times column 3 and delayed by 1 ms" in fl.message


@pytest.mark.parametrize("dofs,f_expected", [((1, 3), 71.18), ((0, 1), 31.10)])
def test_limiting_frequency_of_a_reduced_model(dofs, f_expected, rng):
    # The reduced DSM has poles at the natural frequencies of the removed dofs with the
    # kept ones clamped: for (1, 3) removed dofs 0 and 2 each see 2k: sqrt(2e5)/2π = 71.18
    # Hz (the seed: "around 70 Hz"); for (0, 1), K_bb = k[[2,-1],[-1,1]] has the
    # eigenvalue k(3-√5)/2: 31.10 Hz. Light damping shifts them by < 0.1 %.
    H = bd.seed_4dof().frf(F_FINE)[:, dofs][:, :, dofs]
    d = bd.diagnose(noisy(H, 1e-5, rng), F_FINE)
    step = F_FINE[1] - F_FINE[0]
    assert d.limiting_frequency == pytest.approx(f_expected, abs=1.5 * step)
    (fl,) = of_kind(d, "incompleteness")
    assert fl.band[0] == d.limiting_frequency and fl.band[1] == F_FINE[-1]


def _with_absorber(f_x, m_x, at=1):
    """The seed's 4-dof chain with a small unmeasured mass on a spring at dof ``at``."""
    s = bd.seed_4dof()
    M, K, C = (np.zeros((5, 5)) for _ in range(3))
    M[:4, :4], K[:4, :4], C[:4, :4] = s.M, s.K, s.C
    k_x = m_x * (2 * np.pi * f_x) ** 2
    c_x = 2 * 0.01 * np.sqrt(k_x * m_x)
    M[4, 4] = m_x
    for A, val in ((K, k_x), (C, c_x)):
        A[at, at] += val
        A[4, 4] += val
        A[at, 4] -= val
        A[4, at] -= val
    return bd.System(M, K, C)


def test_weak_mode_of_an_unmeasured_part(rng):
    # A 10 g absorber tuned to 53 Hz, next to the 50.3 Hz mode, measured only through
    # dof 1: its mode shows as a small peak of the lower singular values only (Fig. 23).
    H = _with_absorber(53.0, 0.01).frf(F_FINE)[:, :4, :4]
    d = bd.diagnose(noisy(H, 1e-5, rng), F_FINE)
    weak = of_kind(d, "weak_mode")
    assert weak, d.report()
    assert all(abs(0.5 * sum(fl.band) - 53.0) < 1.5 for fl in weak)
    # it couples into the chain's 50.3 Hz mode, so the measured dofs see it with that
    # mode's shape, (1, 1, 0, -1) for this chain of equal masses: dofs 0, 1 and 3
    assert all(fl.dofs == (0, 1, 3) for fl in weak)


@pytest.mark.parametrize("seed", range(6))
def test_random_chains_raise_no_weak_mode(seed, rng):
    # Sorted singular values of non-proportionally damped chains cross with ratios of
    # 0.7-0.9 at the crossing peaks: none may be taken for a weak mode.
    s = random_system(3 + seed, seed=seed)
    d = bd.diagnose(noisy(s.frf(F), 1e-4, rng), F)
    assert "weak_mode" not in d.kinds() and "incompleteness" not in d.kinds()


@pytest.mark.parametrize("kind", ["receptance", "mobility", "accelerance"])
def test_conjugated_data_are_detected(kind, rng):
    H = noisy(bd.seed_4dof().frf(F, kind), 1e-4, rng)
    assert of_kind(bd.diagnose(H, F, kind=kind), "conjugated") == []
    if kind == "mobility":  # H⁻¹ -> −conj H⁻¹ passes both votes: a flag, no warning
        d = bd.diagnose(H.conj(), F, kind=kind)
    else:
        with pytest.warns(bd.ConventionWarning, match="conjugated"):
            d = bd.diagnose(H.conj(), F, kind=kind)
    (fl,) = of_kind(d, "conjugated")
    assert fl.dofs == (0, 1, 2, 3)
    assert "conj" in fl.message
    # a conjugated mobility keeps Imag H_r < 0 but turns the mass negative
    assert ("negative mass" in fl.message) == (kind == "mobility")


def test_accelerance_labelled_receptance_looks_conjugated():
    # -ω²H has Imag > 0 on the diagonal: the convention check catches the wrong kind too.
    Ha = bd.seed_4dof().frf(F, "accelerance")
    with pytest.warns(bd.ConventionWarning, match="accelerance read as receptance"):
        assert of_kind(bd.diagnose(Ha, F, noise=1e-4), "conjugated")


# ----------------------------------------------------------------------------- CLI


def test_cli_diagnose_reports_and_writes(tmp_path, capsys, rng):
    import json

    from bayesdsm import cli

    H = noisy(bd.seed_4dof().frf(F, "mobility"), 1e-4, rng)
    H[:, 1, :] *= 1.1
    path = tmp_path / "frf.npz"
    np.savez(path, H=H, freqs=F, kind="mobility")
    out = tmp_path / "diag"
    assert cli.main(["diagnose", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "non_reciprocal" in text and "(mobility)" in text
    summary = json.loads((out / "diagnose.json").read_text())
    assert [fl["kind"] for fl in summary["flags"]] == ["non_reciprocal"]
    assert summary["flags"][0]["dofs"] == [1]
    assert (out / "diagnose_singular_values.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_diagnose_rejects_a_bad_file(tmp_path, capsys):
    from bayesdsm import cli

    path = tmp_path / "frf.npz"
    np.savez(path, H=np.ones((4, 2, 2), complex))
    assert cli.main(["diagnose", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "freqs" in capsys.readouterr().err
    assert cli.main(["diagnose", str(tmp_path / "missing.npz")]) == 2


# ----------------------------------------------------------------------------- effects


def test_flags_of_the_testsim_effects(rng):
    # The measurement effects simulated by bayesdsm.testsim raise the flag of their cause.
    from bayesdsm import testsim

    H = bd.seed_4dof().frf(F)
    roving = testsim.mass_loading(H, F, [0.0, 0.0, 0.05, 0.0])  # 50 g shaker head at dof 2
    (fl,) = of_kind(bd.diagnose(noisy(roving, 1e-4, rng), F), "non_reciprocal")
    assert fl.dofs == (2,)
    mimo = testsim.mass_loading(H, F, 0.05, test="mimo")  # one heavier, reciprocal structure
    assert bd.diagnose(noisy(mimo, 1e-4, rng), F).flags == []
    hidden = testsim.unmeasured_mode(bd.seed_4dof().frf(F_FINE), F_FINE, 30.0, dof=1, mass=0.02)
    weak = of_kind(bd.diagnose(noisy(hidden, 1e-5, rng), F_FINE), "weak_mode")
    assert weak and all(abs(0.5 * sum(fl.band) - 30.0) < 1.5 for fl in weak)
