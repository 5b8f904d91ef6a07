"""criticize: input validation, determinism, known settings, and hidden effects found."""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.criticism import EFFECTS, case_list, criticize, hidden_case, score
from bayesdsm.systems import System, random_system


@pytest.fixture(scope="module")
def gain_case():
    return hidden_case("channel_gain", 7, n=3, n_freq=120)


def test_validation(gain_case):
    c = gain_case
    with pytest.raises(ValueError, match="effects"):
        criticize(c.H, c.freqs, effects=["viscosity"])
    with pytest.raises(ValueError, match="effects"):
        criticize(c.H, c.freqs, effects=[])
    with pytest.raises(ValueError, match="settings key"):
        criticize(c.H, c.freqs, settings={"window": 1.0})
    with pytest.raises(ValueError, match="settings"):
        criticize(c.H, c.freqs, settings={"exponential_window_tau_s": -1.0})
    with pytest.raises(TypeError, match="settings"):
        criticize(c.H, c.freqs, settings=[1.0])
    with pytest.raises(ValueError, match="kind"):
        criticize(c.H, c.freqs, kind="velocity")
    with pytest.raises(TypeError, match="H"):
        criticize(c.H.real, c.freqs)
    with pytest.raises(ValueError, match="freqs"):
        criticize(c.H, c.freqs[:-1])
    with pytest.raises(ValueError, match="too few"):
        criticize(c.H[:3], c.freqs[:3])
    with pytest.raises(TypeError, match="seed"):
        criticize(c.H, c.freqs, seed="a")


def test_same_seed_same_result(gain_case):
    c = gain_case
    a = criticize(c.H, c.freqs, seed=3, effects=["channel_gain"])
    b = criticize(c.H, c.freqs, seed=3, effects=["channel_gain"])
    assert a.cause == b.cause == "channel_gain"
    assert a.findings[0].delta_elpd == b.findings[0].delta_elpd
    assert np.array_equal(a.extended.draws("C"), b.extended.draws("C"))


def test_result_shapes_and_report(gain_case):
    c = gain_case
    r = criticize(c.H, c.freqs, seed=0, effects=["channel_gain", "mass_loading"])
    assert r.cause == "channel_gain"
    f = r.findings[0]
    assert f.location == c.location
    assert set(f.estimate) == {"gain"} and set(f.interval) == {"gain"}
    assert {"residual_ratio", "C_change", "L_change"} <= set(f.gain)
    ll = r.base.idata["log_likelihood"]["H"]
    assert ll.dims == ("chain", "draw", "freq") and ll.shape[-1] == c.freqs.size
    assert r.extended.draws("C").shape[1:] == (3, 3)
    lo, hi = r.extended.interval("gain")
    assert lo <= f.estimate["gain"] <= hi
    md = r.report()
    assert "channel_gain" in md and "exponential window" in md


def test_mobility_input_gives_the_same_answer(gain_case):
    c = gain_case
    Hm = c.H * (2j * np.pi * c.freqs)[:, None, None]
    a = criticize(c.H, c.freqs, seed=0, effects=["channel_gain"])
    b = criticize(Hm, c.freqs, kind="mobility", seed=0, effects=["channel_gain"])
    assert a.findings[0].estimate["gain"] == pytest.approx(b.findings[0].estimate["gain"], rel=1e-6)


def test_known_exponential_window_recovers_the_unwindowed_damping(rng):
    # Records windowed by exp(-t/τ): H_w(ω) = H(jω + 1/τ). Without the setting the base
    # model's C absorbs 2M/τ; with it, C is the structure's own. Noise 0.3 %: the
    # relative error of C is then a few 1e-3 (Laplace sd), so 3e-2 is a wide bound,
    # while 2M/τ is ~50 % of C here.
    sys = random_system(3, seed=5)
    fn = sys.natural_frequencies()
    f = np.linspace(0.6 * fn[0], 1.25 * fn[-1], 150)
    tau = 0.5
    s = 1 / tau + 2j * np.pi * f
    H = np.linalg.inv(sys.K + s[:, None, None] ** 2 * sys.M + s[:, None, None] * sys.C)
    H = H + 0.003 * np.abs(H) / np.sqrt(2) * (
        rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)
    )
    r = criticize(
        H, f, seed=0, effects=["structural_damping"], settings={"exponential_window_tau_s": tau}
    )
    C = r.base.mean("C")
    assert np.linalg.norm(C - sys.C) / np.linalg.norm(sys.C) < 3e-2
    plain = criticize(H, f, seed=0, effects=["structural_damping"])
    Cw = plain.base.mean("C")
    assert np.linalg.norm(Cw - (sys.C + 2 * sys.M / tau)) / np.linalg.norm(sys.C) < 3e-2
    assert r.cause == plain.cause == "none"


def test_effects_are_all_the_contract_names():
    assert set(EFFECTS) == {
        "structural_damping",
        "frequency_dependent_damping",
        "leakage",
        "mass_loading",
        "channel_gain",
        "channel_delay",
        "unmeasured_mode",
        "exponential_window",
    }


#: The fast subset: the first seeded case of every effect and two null cases, smaller
#: (3 dofs, 150 lines) than the full set. Each must be named right; coverage of the
#: estimates is a rate, checked on the full set only.
FAST = [(e, s) for e, s in case_list(1, 2)]


@pytest.mark.parametrize(("effect", "seed"), FAST)
def test_hidden_effect_named(effect, seed):
    case = hidden_case(effect, seed, n=3, n_freq=150)
    res = score(case, criticize(case.H, case.freqs, seed=seed))
    assert res["correct"], res


def test_public_names():
    assert bd.criticize is criticize
    assert isinstance(hidden_case("none", 0).system, System)


@pytest.mark.slow
def test_hidden_effect_rates():
    # The acceptance: >= 60 effect cases (9 x 7) and >= 20 null cases; named right
    # >= 90 %, truth inside the 90 % interval >= 80 %, "none" on null cases >= 90 %.
    rows = []
    for effect, seed in case_list(9, 20):
        case = hidden_case(effect, seed)
        rows.append(score(case, criticize(case.H, case.freqs, seed=seed)))
    eff = [r for r in rows if r["effect"] != "none"]
    null = [r for r in rows if r["effect"] == "none"]
    cov = [r["covered"] for r in eff if r["covered"] is not None]
    assert len(eff) >= 60 and len(null) >= 20
    assert np.mean([r["correct"] for r in eff]) >= 0.9
    assert np.mean(cov) >= 0.8
    assert np.mean([r["correct"] for r in null]) >= 0.9


def test_identifications_roundtrip(gain_case, tmp_path):
    c = gain_case
    r = criticize(c.H, c.freqs, seed=0, effects=["channel_gain"])
    assert isinstance(r.base, bd.Identification) and isinstance(r.extended, bd.Identification)
    assert r.extended.idata.attrs["effect"] == "channel_gain"
    # Independent draws: bulk ESS ~ the 400 draws (min over 18 elements above 200).
    assert r.base.converged and r.base.ess_min > 200
    back = bd.load(r.extended.to_netcdf(tmp_path / "ext.nc"))
    assert np.array_equal(back.draws("gain"), r.extended.draws("gain"))


def test_save_writes_report_and_plots(gain_case, tmp_path):
    c = gain_case
    r = criticize(c.H, c.freqs, seed=0, effects=["channel_gain", "structural_damping"])
    paths = r.save(tmp_path)
    assert [p.name for p in paths] == ["criticism.md", "criticism_elpd.png", "criticism_L.png"]
    assert all(p.stat().st_size > 0 for p in paths)
    assert "Cause: channel_gain" in paths[0].read_text()
    assert r.curves["elpd_gain"]["channel_gain"].shape == c.freqs.shape


def test_laplace_base_posterior_matches_emcee_identify():
    # criticize's base model is the viscous FRF-likelihood model of bd.identify with the
    # noise level estimated; its Laplace draws must match emcee's posterior. Monte Carlo
    # error of a mean: sd/√400 (Laplace) and sd/√ESS (emcee, ESS >= 400), ~0.07 sd
    # combined, so 0.3 sd is > 4 of those over 18 elements; an sd from 400 draws has
    # ~3.5 % error, so the ratio must lie in [0.8, 1.25].
    c = hidden_case("none", 11, n=3, n_freq=150)
    r = criticize(c.H, c.freqs, seed=0, effects=["channel_gain"])
    idn = bd.identify(c.H, c.freqs, seed=0)
    for name in ("C", "K", "M"):
        a, b = r.base.draws(name), idn.draws(name)
        assert np.max(np.abs(a.mean(0) - b.mean(0)) / b.std(0)) < 0.3, name
        ratio = a.std(0) / b.std(0)
        assert 0.8 < ratio.min() and ratio.max() < 1.25, name


def test_known_noise_matches_estimated(gain_case):
    # With the true relative level given, the gain estimate and its interval are those of
    # the estimated-level fit up to the level's own uncertainty (a few %, 120x9 lines).
    c = gain_case
    a = criticize(c.H, c.freqs, seed=0, effects=["channel_gain"])
    b = criticize(c.H, c.freqs, seed=0, effects=["channel_gain"], noise=c.noise)
    assert b.cause == a.cause == "channel_gain"
    assert "noise_scale" not in b.base.var_names
    ga, gb = a.findings[0], b.findings[0]
    assert gb.estimate["gain"] == pytest.approx(ga.estimate["gain"], rel=1e-3)
    wa = ga.interval["gain"][1] - ga.interval["gain"][0]
    wb = gb.interval["gain"][1] - gb.interval["gain"][0]
    assert 0.7 < wb / wa < 1.4
    with pytest.raises(ValueError, match="noise"):
        criticize(c.H, c.freqs, noise=-1.0)


def test_one_dof_skips_what_needs_reciprocity(rng):
    sys = System([[1.0]], [[1e5]], [[20.0]])
    f = np.linspace(20, 90, 80)
    H = sys.frf(f)
    H = H + 0.003 * np.abs(H) * (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape))
    r = criticize(H, f, seed=0, effects=["channel_gain", "structural_damping"])
    assert [fd.effect for fd in r.findings] == ["structural_damping"]
    assert any("channel_gain" in t for t in r.checks["failed_models"])


def test_cli_criticize_names_a_hidden_gain_and_writes_the_report(tmp_path, capsys):
    from bayesdsm import cli
    from bayesdsm.criticism.simulate import hidden_case

    case = hidden_case("channel_gain", seed=3, n_freq=120)
    path = tmp_path / "frf.npz"
    np.savez(path, H=case.H, freqs=case.freqs)
    out = tmp_path / "crit"
    assert cli.main(["criticize", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "cause 'channel_gain'" in text
    report = (out / "criticism.md").read_text()
    assert "channel_gain" in report
    assert any(p.suffix == ".png" and p.read_bytes()[:4] == b"\x89PNG" for p in out.iterdir())


def test_cli_criticize_rejects_a_bad_file(tmp_path, capsys):
    from bayesdsm import cli

    assert cli.main(["criticize", str(tmp_path / "missing.npz")]) == 2
    assert "FILE must be an existing" in capsys.readouterr().err


def test_noise_free_data_name_no_cause_and_score_no_difference():
    # Exact H of the seed's chain: the base model is the truth, so no effect can gain.
    # Without the floor on the estimated noise level (R2_FLOOR, relative 1e-9) the
    # fitted r was ~1e-15 and round-off differences between models scored ΔELPD of
    # 15433 ± 8934; with it no effect may gain more than the naming threshold's floor
    # of 4 (extra parameters only cost: about 1 each in PSIS-LOO, so ΔELPD <= ~0).
    s = bd.seed_4dof()
    f = 0.5 * np.arange(1, 241)
    res = criticize(s.frf(f), f, seed=0)
    assert res.cause == "none"
    # (an unreliable comparison has no ΔELPD, NaN, and is never ranked)
    assert all(x.delta_elpd < 4.0 or not x.reliable for x in res.findings), [
        (x.effect, x.delta_elpd, x.reliable) for x in res.findings
    ]
