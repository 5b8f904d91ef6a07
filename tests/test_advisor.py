"""advise_dofs: the first-order predicted error of C against Monte Carlo, and the search."""

import itertools

import numpy as np
import pytest
from scipy.stats import spearmanr

import bayesdsm as bd
import bayesdsm.advisor as advisor
from bayesdsm.systems import random_system

F = np.linspace(0.5, 110.0, 240)
#: Monte Carlo realisations: the relative sd of an RMS error from R draws of a nearly
#: Gaussian δC is ~1/sqrt(2R) = 5 % at R = 200, small next to the factor 1.5 of issue 5.
R = 200
FACTOR = 1.5


def cnoise(rng, shape):
    return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)


def measured_errors(H, sd, subsets, band, rng, F=F):
    """RMS relative Frobenius error of C from the seed's Eq. 4 over R noisy copies of H.

    The reference is C of the noise-free sub-matrix over the same band, which is what the
    predicted (variance) error is about. Vectorised over realisations and lines.
    """
    sel = (F >= band[0]) & (F <= band[1])
    w = 2 * np.pi * F[sel]
    Hn = (H + sd * cnoise(rng, (R, *H.shape)))[:, sel]
    out = {}
    for sub in subsets:
        ix = np.asarray(sub)
        C0 = np.einsum("k,kij->ij", w, np.linalg.inv(H[sel][:, ix][:, :, ix]).imag) / np.sum(w**2)
        Cr = np.einsum("k,rkij->rij", w, np.linalg.inv(Hn[:, :, ix][:, :, :, ix]).imag) / np.sum(w**2)
        err2 = np.sum((Cr - C0) ** 2, axis=(1, 2))
        out[sub] = np.sqrt(err2.mean()) / np.linalg.norm(C0)
    return out


F_BEAM = np.linspace(5.0, 420.0, 240)  # the FE beam's first three flexible modes

CASES = {
    # system, grid, band (Hz), noise model: "rel" = sd r|H| (contract float), "abs" =
    # r·max|H| (the seed's "% of the dynamic range"). All have margins >= ~0.5 (the
    # smallest singular value stays near or above the noise floor), where first order holds.
    "seed4-rel": (bd.seed_4dof, F, (0.5, 25.0), "rel", 1e-4),
    "seed4-abs": (bd.seed_4dof, F, (0.5, 25.0), "abs", 1e-5),
    "seed4-full-band": (bd.seed_4dof, F, (0.5, 110.0), "rel", 1e-4),
    "seed6-rel": (bd.seed_6dof, F, (2.0, 110.0), "rel", 1e-4),
    # the FE beam measured at 6 points (Hylok's beam), constrained-layer damping
    "fe-beam6-rel": (lambda: bd.fe_beam(points=6, damping="cld"), F_BEAM, (5.0, 420.0), "rel", 1e-4),
}


@pytest.mark.parametrize("case", CASES)
def test_predicted_error_ranks_and_matches_monte_carlo(case, rng):
    make, F, band, model, r = CASES[case]
    H = make().frf(F)
    sd = r * np.abs(H) if model == "rel" else np.full(H.shape, r * np.abs(H).max())
    Hn = H + sd * cnoise(rng, H.shape)  # the one measurement the advisor sees
    noise = r if model == "rel" else sd
    n = H.shape[1]
    adv = bd.advise_dofs(Hn, F, noise=noise, band=band, top=1000)
    measured = measured_errors(H, sd, [c.dofs for c in adv.ranking], band, rng, F)
    for size in range(2, n + 1):
        cands = adv.by_size[size]
        assert len(cands) == len(list(itertools.combinations(range(n), size)))
        pred = np.array([c.predicted_error for c in cands])
        meas = np.array([measured[c.dofs] for c in cands])
        ratio = pred / meas
        assert np.all((ratio > 1 / FACTOR) & (ratio < FACTOR)), (size, ratio)
        if len(cands) >= 3:
            assert spearmanr(pred, meas).statistic >= 0.8, size


@pytest.mark.slow
@pytest.mark.parametrize("size", [3, 6])
def test_fe_beam_12_points_all_subsets_match_monte_carlo(size, rng):
    # The seed's 12-point damped beam (FE model), all 220 / 924 subsets of a size, 0.001 %
    # noise (margins >= 0.35). At 9 points and more, or at 0.01 % noise, some subsets
    # have noise-dominated lines and the measured error has a heavy tail the first-order
    # prediction misses (studies/dof_selection.py reports those cases).
    H = bd.fe_beam(points=12, damping="cld").frf(F_BEAM)
    sd = 1e-5 * np.abs(H)
    Hn = H + sd * cnoise(rng, H.shape)
    adv = bd.advise_dofs(Hn, F_BEAM, noise=1e-5, sizes=[size], band=(5.0, 420.0), top=5000)
    cands = adv.by_size[size]
    assert len(cands) == len(list(itertools.combinations(range(12), size)))
    measured = measured_errors(H, sd, [c.dofs for c in cands], (5.0, 420.0), rng, F_BEAM)
    pred = np.array([c.predicted_error for c in cands])
    meas = np.array([measured[c.dofs] for c in cands])
    assert spearmanr(pred, meas).statistic >= 0.8
    assert np.all((pred / meas > 1 / FACTOR) & (pred / meas < FACTOR))


@pytest.mark.parametrize("model", ["relative", "absolute"])
def test_estimated_noise_gives_the_same_prediction_within_the_factor(model, rng):
    # With noise=None the noise model and level are estimated from the one measurement
    # (biased up by <= 30 % on this coarse grid): the prediction stays within the factor.
    H = bd.seed_4dof().frf(F)
    if model == "relative":
        sd = 1e-4 * np.abs(H)
    else:
        sd = 1e-5 * np.abs(H).max(axis=0, keepdims=True) * np.ones(H.shape)
    Hn = H + sd * cnoise(rng, H.shape)
    adv = bd.advise_dofs(Hn, F, band=(0.5, 25.0))
    assert adv.noise_model == model
    if model == "relative":
        assert adv.noise_level == pytest.approx(1e-4, rel=0.3)
    measured = measured_errors(H, sd, [c.dofs for c in adv.ranking], (0.5, 25.0), rng)
    for c in adv.ranking:
        assert 1 / FACTOR < c.predicted_error / measured[c.dofs] < FACTOR


def test_prediction_is_linear_in_the_noise_level():
    # First order: the predicted error is proportional to the noise sd.
    H = bd.seed_4dof().frf(F)
    a1 = bd.advise_dofs(H, F, noise=1e-6, top=100)
    a2 = bd.advise_dofs(H, F, noise=2e-6, top=100)
    for c1 in a1.ranking:
        c2 = next(c for c in a2.ranking if c.dofs == c1.dofs)
        assert c2.predicted_error == pytest.approx(2 * c1.predicted_error, rel=1e-6)


def test_seed_4_to_2_dof_improvement():
    # Seed Figs. 9-10: the 2-dof model of dofs 2 and 4 (0-based 1, 3) identifies the damping
    # far better than the 4-dof model below 25 Hz, and is complete there (limit ~71 Hz).
    H = bd.seed_4dof().frf(F)
    sd = np.full(H.shape, 1e-5 * np.abs(H).max())
    adv = bd.advise_dofs(H, F, noise=sd, band=(0.5, 25.0), top=100)
    c24 = next(c for c in adv.by_size[2] if c.dofs == (1, 3))
    full = adv.best(4)
    assert c24.predicted_error < 0.5 * full.predicted_error
    assert c24.complete_in_band and c24.limiting_frequency == pytest.approx(71.18, abs=1.0)
    assert full.limiting_frequency is None and full.coverage == 1.0
    # over the whole range the same 2 dofs are incomplete in the band
    adv_full = bd.advise_dofs(H, F, noise=sd, top=100)
    c24 = next(c for c in adv_full.by_size[2] if c.dofs == (1, 3))
    assert not c24.complete_in_band
    assert adv_full.ranking[0].dofs == (0, 1, 2, 3)


@pytest.mark.parametrize("seed", [4, 6])
def test_exchange_search_finds_the_exhaustive_optimum(seed, monkeypatch):
    # On random 8-dof chains the greedy + exchange search must reach the same best
    # subset as the enumeration, for every size.
    H = random_system(8, seed=seed).frf(F)
    exhaustive = bd.advise_dofs(H, F, noise=1e-5, band=(0.5, 60.0))
    monkeypatch.setattr(advisor, "MAX_EXHAUSTIVE", 0)
    searched = bd.advise_dofs(H, F, noise=1e-5, band=(0.5, 60.0))
    assert set(searched.search.values()) == {"exchange"}
    assert set(exhaustive.search.values()) == {"exhaustive"}
    for size in range(2, 9):
        assert searched.best(size).dofs == exhaustive.best(size).dofs, size


def test_ranking_fields_and_helpers():
    H = bd.seed_6dof().frf(F)
    adv = bd.advise_dofs(H, F, noise=1e-4, band=(2.0, 30.0), sizes=[2, 4], top=3)
    assert sorted(adv.by_size) == [2, 4]
    assert all(len(cs) == 3 for cs in adv.by_size.values())
    keys = [(not c.complete_in_band, c.predicted_error) for c in adv.ranking]
    assert keys == sorted(keys)
    assert all(np.isfinite(keys[i][1]) for i in range(len(keys)))
    assert adv.best(4) == adv.by_size[4][0]
    sizes, err = adv.tradeoff()
    assert list(sizes) == [2, 4] and err.shape == (2,)
    for c in adv.ranking:
        assert 0.0 <= c.coverage <= 1.0 and c.margin > 0
        assert c.dofs == tuple(sorted(c.dofs))
    rec = adv.recommend(max_error=1.0)
    assert rec is not None and rec.size == 4
    assert adv.recommend(max_error=1e-12) is None
    assert "recommended" in adv.report()


def test_singular_subsets_rank_last():
    # A dead channel on lines 100-109 makes every subset holding dof 2 singular there.
    H = bd.seed_4dof().frf(F)
    H[100:110, 2, :] = 0
    adv = bd.advise_dofs(H, F, noise=1e-4, sizes=[2, 3], top=100)
    bad = [c for c in adv.ranking if 2 in c.dofs]
    assert all(c.predicted_error == np.inf for c in bad)
    assert adv.ranking[-len(bad) :] == bad and 2 not in adv.best(2).dofs


def test_bad_input_is_rejected():
    H = bd.seed_4dof().frf(F)
    with pytest.raises(ValueError, match="sizes"):
        bd.advise_dofs(H, F, noise=1e-4, sizes=[0, 2])
    with pytest.raises(ValueError, match="sizes"):
        bd.advise_dofs(H, F, noise=1e-4, sizes=[5])
    with pytest.raises(ValueError, match="band"):
        bd.advise_dofs(H, F, noise=1e-4, band=(200.0, 300.0))
    with pytest.raises(ValueError, match="band"):
        bd.advise_dofs(H, F, noise=1e-4, band=(30.0, 10.0))
    with pytest.raises(ValueError, match="top"):
        bd.advise_dofs(H, F, noise=1e-4, top=0)
    with pytest.raises(ValueError, match="size must be one of"):
        bd.advise_dofs(H, F, noise=1e-4).best(1)
    with pytest.raises(ValueError, match="too few"):
        bd.advise_dofs(H[:8], F[:8])
    adv = bd.advise_dofs(H, F, noise=1e-4, sizes=[2])
    for bad in ("x", 0.0, -1.0, np.nan, None):
        with pytest.raises((ValueError, TypeError), match="max_error"):
            adv.recommend(bad)


def test_cli_advise_reports_and_writes(tmp_path, capsys, rng):
    import json

    from bayesdsm import cli

    H = bd.seed_4dof().frf(F)
    Hn = H + 1e-4 * np.abs(H) * cnoise(rng, H.shape)
    path = tmp_path / "frf.npz"
    np.savez(path, H=Hn, freqs=F)
    out = tmp_path / "adv"
    argv = [
        "advise",
        str(path),
        "--out",
        str(out),
        "--band",
        "0.5",
        "25",
        "--noise",
        "1e-4",
        "--max-error",
        "0.03",
    ]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "recommended" in text
    summary = json.loads((out / "advise.json").read_text())
    adv = bd.advise_dofs(Hn, F, noise=1e-4, band=(0.5, 25.0))
    assert summary["recommended"]["dofs"] == list(adv.recommend(0.03).dofs)
    assert summary["best_by_size"]["2"]["predicted_error"] == adv.best(2).predicted_error
    assert (out / "advise_tradeoff.png").read_bytes()[:4] == b"\x89PNG"
    assert cli.main(["advise", str(path), "--out", str(out), "--sizes", "9"]) == 2


def test_candidate_limits_agree_with_diagnose(rng):
    # The advisor's limiting frequency of a subset is diagnose's on that sub-matrix.
    H = bd.seed_4dof().frf(F)
    Hn = H + 1e-4 * np.abs(H) * cnoise(rng, H.shape)
    adv = bd.advise_dofs(Hn, F, noise=1e-4, top=100)
    for c in adv.ranking:
        ix = np.asarray(c.dofs)
        d = bd.diagnose(Hn[:, ix][:, :, ix], F, noise=1e-4)
        assert c.limiting_frequency == d.limiting_frequency, c.dofs


@pytest.mark.slow
def test_dof_selection_study_quick(tmp_path):
    # The study's headline claims, from its own JSON (python studies/dof_selection.py).
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "studies" / "dof_selection.py"
    subprocess.run(
        [sys.executable, str(script), "--out", str(tmp_path), "--quick"],
        check=True,
        env={"PYTHONPATH": str(script.parents[1]), "PATH": ""},
    )
    res = json.loads((tmp_path / "dof_selection.json").read_text())
    a, b = res["part_a_seed_4_to_2"], res["part_b_beam_12_to_6"]
    assert a["measured_error_dofs_2_4"] < 0.5 * a["measured_error_4dof"]
    assert a["limiting_frequency_2dof_hz"] == pytest.approx(71.18, abs=0.5)
    assert b["advisor_best_6"]["measured_error"] < b["measured_error_every_other_6"]
    assert b["measured_error_every_other_6"] < 0.2 * b["measured_error_12dof"]


def test_predicted_error_is_the_documented_first_order_formula(rng):
    # advise_dofs sums the first-order variances without forming them; the documented
    # formula written out element by element (einsum over a, b) must give the same number
    # up to round-off (different summation order: 1e-12 relative is ~1e4 ulp).
    H = bd.seed_6dof().frf(F)
    sd = 1e-4 * np.abs(H) * (1.0 + rng.random(H.shape))
    band = (2.0, 60.0)
    adv = bd.advise_dofs(H, F, noise=sd, sizes=[2, 3, 6], band=band, top=100)
    sel = (F >= band[0]) & (F <= band[1])
    w = 2 * np.pi * F[sel]
    for c in adv.ranking:
        ix = np.asarray(c.dofs)
        S = np.linalg.inv(H[sel][:, ix][:, :, ix])
        s2 = sd[sel][:, ix][:, :, ix] ** 2
        varL = 0.5 * np.einsum("kia,kab,kbj->kij", np.abs(S) ** 2, s2, np.abs(S) ** 2)
        V = np.sum(w[:, None, None] ** 2 * varL) / np.sum(w**2) ** 2
        c2 = np.sum((np.einsum("k,kij->ij", w, S.imag) / np.sum(w**2)) ** 2)
        np.testing.assert_allclose(c.predicted_error, np.sqrt(V / max(c2 - V, 1e-2 * c2)), rtol=1e-12)


def test_variance_total_matches_the_full_propagation(rng):
    from bayesdsm.propagation import dsm_std, dsm_var, dsm_var_total

    S = rng.standard_normal((7, 3, 5, 5)) + 1j * rng.standard_normal((7, 3, 5, 5))
    var = rng.random((7, 3, 5, 5))
    np.testing.assert_allclose(dsm_var_total(S, var), dsm_var(S, var).sum(axis=(-2, -1)), rtol=1e-13)
    np.testing.assert_allclose(dsm_std(S, np.sqrt(var)) ** 2, dsm_var(S, var), rtol=1e-13)


def test_threads_and_chunks_do_not_change_the_advice(monkeypatch):
    H = bd.seed_6dof().frf(F)

    def run(workers, chunk):
        monkeypatch.setattr(advisor, "_WORKERS", workers)
        monkeypatch.setattr(advisor, "_CHUNK", chunk)
        adv = bd.advise_dofs(H, F, noise=1e-4, band=(2.0, 60.0), top=100)
        return [
            (c.dofs, c.predicted_error, c.limiting_frequency, c.coverage, c.margin) for c in adv.ranking
        ]

    small = 3 * F.size * 36  # a few subsets per chunk: several chunks for every size
    one, two = run(1, small), run(2, small)
    assert one == two  # the same chunks, whichever thread runs them: bit-identical
    # other chunk sizes change BLAS blocking of the sums over lines: round-off only
    # (a sum of 240 terms: a few ulp, 1e-13 relative is ~500 ulp)
    big = run(2, 10**9)
    assert [c[0] for c in big] == [c[0] for c in one]
    assert [c[2] for c in big] == [c[2] for c in one]  # limiting frequencies: lines of F
    np.testing.assert_allclose(
        [(c[1], c[3], c[4]) for c in big], [(c[1], c[3], c[4]) for c in one], rtol=1e-13
    )
