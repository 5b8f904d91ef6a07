"""Honest comparisons (issue 13 items 1, 6) and the measured-quantity effects (item 2)."""

from types import SimpleNamespace

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.criticism import criticize, hidden_case
from bayesdsm.criticism import critique as cr
from bayesdsm.criticism.compare import BLOCK_LINES, absurd, block_starts, loo_blocks
from bayesdsm.criticism.honest import score
from bayesdsm.criticism.leakage import truncated
from bayesdsm.io.records import Dof, FRFData
from bayesdsm.systems import System, random_system
from bayesdsm.testsim import leakage_model


def free_chain():
    # 3 masses joined by springs and dashpots only: one undamped rigid-body mode.
    M = np.diag([1.0, 2.0, 1.5])
    K = np.zeros((3, 3))
    for i, k in enumerate((1e4, 2e4)):
        K[i : i + 2, i : i + 2] += k * np.array([[1, -1], [-1, 1]])
    return System(M, K, 1e-4 * K)


@pytest.mark.parametrize("output,p", [("acceleration", 2), ("velocity", 1), ("displacement", 0)])
def test_truncation_of_the_measured_signal_is_exact_with_rigid_body_modes(output, p):
    # Independent route: testsim's pole–residue closed form with its rigid-body terms,
    # continuous-time truncation, converted to receptance. Round-off only (cond ~1e4).
    sys = free_chain()
    f = np.linspace(2.0, 60.0, 200)
    T = 0.7
    H_ref = leakage_model(sys, f, T, output=output, kind="receptance")
    s = 2j * np.pi * f
    H = truncated(sys.M[None], sys.K[None], sys.C[None], s, np.array([T]), p)[0]
    assert np.linalg.norm(H - H_ref) / np.linalg.norm(H_ref) < 1e-10


def test_long_record_of_acceleration_is_the_frf():
    sys = random_system(4, seed=3)
    f = np.linspace(2.0, 60.0, 100)
    H = truncated(sys.M[None], sys.K[None], sys.C[None], 2j * np.pi * f, np.array([1e3]), 2)[0]
    assert np.linalg.norm(H - sys.frf(f)) / np.linalg.norm(sys.frf(f)) < 1e-10


def test_blocks_cover_every_line_once():
    st = block_starts(103)
    assert st[0] == 0 and np.all(np.diff(st) >= BLOCK_LINES)
    ll = np.random.default_rng(0).normal(size=(4, 100, 103)) * 1e-3
    elpd, k = loo_blocks(ll, st)
    assert elpd.shape == k.shape == st.shape
    # Draws that barely vary: every block's LOO is its mean log-likelihood sum.
    ref = np.add.reduceat(ll.mean(axis=(0, 1)), st)
    np.testing.assert_allclose(elpd, ref, atol=1e-4)


def _fake_run(elpd_b, lppd=0.0, n_freq=100, n=3):
    data = SimpleNamespace(freqs=np.zeros(n_freq), n=n)
    return SimpleNamespace(
        elpd_b=np.asarray(elpd_b, float),
        k_b=np.zeros(len(elpd_b)),
        lppd=lppd,
        effect=SimpleNamespace(data=data),
        fit=None,
    )


def test_absurd_or_non_finite_comparisons_are_not_ranked():
    base = _fake_run(np.zeros(20))
    bad = _fake_run(np.r_[-1.99e46, np.zeros(19)])
    good = _fake_run(np.full(20, 3.0), lppd=100.0)
    (s_bad, s_good), _ = score(base, [bad, good], block_starts(100), np.random.default_rng(0), 10)
    assert not s_bad.reliable and np.isnan(s_bad.delta) and "absurd" in s_bad.note
    assert s_good.reliable and s_good.delta == pytest.approx(60.0)
    assert absurd(np.nan, 100, 9) and absurd(1e46, 100, 9) and not absurd(1e4, 100, 9)


@pytest.fixture(scope="module")
def freqdep():
    case = hidden_case("frequency_dependent_damping", 2, n=3, n_freq=120)
    return case, criticize(case.H, case.freqs, seed=0)


def test_every_finding_is_honest_and_the_base_check_comes_first(freqdep):
    case, r = freqdep
    assert r.cause == "frequency_dependent_damping"
    for f in r.findings:
        assert np.isfinite(f.pareto_k_max) or f.comparison in ("k-fold", "bound")
        assert f.comparison in ("psis-loo", "k-fold", "bound", "exact")
        if f.reliable:
            assert np.isfinite(f.delta_elpd) and np.isfinite(f.delta_elpd_se)
        else:
            assert np.isnan(f.delta_elpd) and f.note
        if f.comparison == "k-fold":  # recomputed because PSIS was unreliable
            assert not (f.pareto_k_max <= 0.7)
    # unreliable findings are ranked after the reliable ones, never named
    rel = [f.reliable for f in r.findings]
    assert rel == sorted(rel, reverse=True)
    # The same model check as identify: the viscous model cannot explain a quadratic
    # damping law, the named effect's model can.
    assert not r.adequacy.adequate
    top = next(f for f in r.findings if f.effect == r.cause)
    assert top.adequate
    rep = r.report()
    assert rep.splitlines()[2].startswith("**Model check: the viscous base model does not")
    assert "frequency_dependent_damping" in rep.split("## Findings")[0]
    assert "nan" not in rep.split("## Posterior")[0].lower()
    assert r.checks["comparison_seconds"] >= r.checks["kfold_seconds"] >= 0


def test_null_case_is_adequate_and_names_none():
    case = hidden_case("none", 1, n=3, n_freq=120)
    r = criticize(case.H, case.freqs, seed=0)
    assert r.cause == "none"
    assert r.adequacy.adequate
    assert "explains these data" in r.report().splitlines()[2]


def test_unknown_exponential_window_is_a_bound_never_a_cause(rng):
    # H(jω + σ) is the viscous system (M, C + 2σM, K + σC + σ²M): the finding gives
    # τ_min = 1/σ_max with C_apparent − 2σ_max M singular; the true τ is ≥ τ_min since the
    # structure's C is PSD. ΔELPD 0 exactly: it is never named.
    sys = random_system(3, seed=5)
    fn = sys.natural_frequencies()
    f = np.linspace(0.6 * fn[0], 1.25 * fn[-1], 150)
    tau = 0.5
    s = 1 / tau + 2j * np.pi * f
    H = np.linalg.inv(sys.K + s[:, None, None] ** 2 * sys.M + s[:, None, None] * sys.C)
    H = H + 0.003 * np.abs(H) / np.sqrt(2) * (
        rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)
    )
    r = criticize(H, f, seed=0, effects=["exponential_window"])
    (fd,) = r.findings
    assert r.cause == "none" and fd.delta_elpd == 0.0 and fd.comparison == "exact"
    lo, hi = fd.interval["tau_s"]
    assert fd.estimate["tau_s"] <= tau * 1.05 and lo <= tau and hi == np.inf
    # the bound is the one of the structure's own C: 1/σ_max with σ_max = λ_min(M⁻¹C_a)/2
    Ca = sys.C + 2 * sys.M / tau
    lam = np.linalg.eigvals(np.linalg.solve(sys.M, Ca)).real.min()
    assert fd.estimate["tau_s"] == pytest.approx(2 / lam, rel=0.05)


def test_known_window_of_accelerance_recovers_the_structure(rng):
    # Measured accelerance under the window is s² H(s), s = 1/τ + jω, not (jω)² H(s).
    sys = random_system(3, seed=5)
    fn = sys.natural_frequencies()
    f = np.linspace(0.6 * fn[0], 1.25 * fn[-1], 150)
    tau = 0.5
    s = (1 / tau + 2j * np.pi * f)[:, None, None]
    A = s**2 * np.linalg.inv(sys.K + s**2 * sys.M + s * sys.C)
    A = A + 0.003 * np.abs(A) / np.sqrt(2) * (
        rng.standard_normal(A.shape) + 1j * rng.standard_normal(A.shape)
    )
    r = criticize(
        A,
        f,
        kind="accelerance",
        seed=0,
        effects=["structural_damping"],
        settings={"exponential_window_tau_s": tau},
    )
    C = r.base.mean("C")
    assert np.linalg.norm(C - sys.C) / np.linalg.norm(sys.C) < 3e-2


def test_frfdata_and_frfestimate_inputs():
    case = hidden_case("channel_gain", 7, n=3, n_freq=120)
    pts = tuple(Dof(10 * (i + 1), "+Z") for i in range(3))
    data = FRFData(case.H, case.freqs, "receptance", pts, pts, np.zeros((3, 3), bool))
    r = criticize(data, seed=0, effects=["channel_gain"])
    ref = criticize(case.H, case.freqs, seed=0, effects=["channel_gain"])
    assert r.cause == ref.cause == "channel_gain"
    (i,) = ref.findings[0].location
    assert r.findings[0].location == (pts[i],)
    with pytest.raises(ValueError, match="freqs"):  # freqs other than the data's own
        criticize(data, case.freqs * 1.01)


def test_frfestimate_exponential_window_becomes_a_known_setting():
    from bayesdsm.testsim import impact, simulate

    sys = random_system(2, seed=1)
    fs, N = 512.0, 1024
    u = impact(N, fs, duration=0.004, delay=0.01, n_in=2)
    a = simulate(sys, u, fs, output="acceleration")
    est = bd.estimate_frf(
        u, a, fs, window=("rect", ("exponential", 0.4)), nperseg=N, overlap=0.0, kind="accelerance"
    )
    H, f, kind, sets = cr._measurement(est, None, "receptance", None)
    assert kind == "accelerance" and sets == {"exponential_window_tau_s": 0.4}
    assert H is est.H and f is est.freqs
    _, _, _, given = cr._measurement(est, None, "accelerance", {"exponential_window_tau_s": 1.0})
    assert given == {"exponential_window_tau_s": 1.0}
    with pytest.raises(ValueError, match="freqs"):
        cr._measurement(est, est.freqs, "receptance", None)
    with pytest.raises(ValueError, match="kind"):
        cr._measurement(est, None, "mobility", None)
