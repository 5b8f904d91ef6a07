"""studies/bayes_vs_dsm.py: the conventional baseline, Table 2(c) with the noise unknown, --quick."""

import json
import runpy
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from bayesdsm.systems import random_system

STUDY = Path(__file__).resolve().parents[1] / "studies" / "bayes_vs_dsm.py"


@pytest.fixture(scope="module")
def study():
    return runpy.run_path(str(STUDY), run_name="study")


def test_conventional_exact_on_proportional_damping(study):
    # The seed's chain has modal (proportional) damping: Eq. 13 with the true poles, and
    # with the poles of a modal fit or of the DSM model of the noise-free H, is exact,
    # and so is Eq. 4 (the viscous model holds exactly).
    errs = study["proportional_control"]()
    assert set(errs) == {"conv_exact", "conv_modal_fit", "conv_frf", "dsm"}
    assert max(errs.values()) < 1e-10


@pytest.mark.parametrize("seed", range(4))
def test_conventional_best_case_is_the_dropped_modal_coupling(study, seed):
    # Analytic truth: with exact modal parameters, Eq. 13 keeps the diagonal of the
    # modal damping Ψᵀ C Ψ (real modes of (M, K)) and drops the rest, so its error is
    # Ψ⁻ᵀ offdiag(ΨᵀCΨ) Ψ⁻¹. The ratio of a complex pole differs from the diagonal term
    # c_rr/(2 Ω_r M_r) only at second order in the coupling (relative O(ζ Ω/ΔΩ) of the
    # dropped part, ζ ≤ 5 % here, the modes of these chains separated by >= 10 %): bound 2 %.
    system = random_system(4, seed=seed)
    fn = system.natural_frequencies()
    f = np.linspace(0.5 * fn[0], 1.2 * fn[-1], 240)
    est, _ = study["conventional_estimates"](system, f, system.frf(f))
    _, Psi = sla.eigh(system.K, system.M)
    modal = Psi.T @ system.C @ Psi
    Pi = np.linalg.inv(Psi)
    dropped = Pi.T @ (modal - np.diag(np.diag(modal))) @ Pi
    bias = est["conv_exact"] - system.C
    assert np.linalg.norm(bias + dropped) <= 0.02 * np.linalg.norm(dropped)
    # the dashpot part makes the damping non-proportional: the bias is not small
    assert np.linalg.norm(dropped) > 0.01 * np.linalg.norm(system.C)
    assert np.allclose(est["conv_exact"], est["conv_exact"].T)


def test_table2c_summary_arithmetic(study):
    rows = [
        {
            "maxerr_dsm": 10.0,
            "maxerr_post_frf": k,
            "maxerr_post_frf_unknown": u,
            "sd_upper_frf": [0.5, 2.0],
            "cover_frf": 1.0,
            "cover_frf_unknown": 0.5,
            "adequate_frf_unknown": a,
            "noise_model_frf_unknown": "relative",
        }
        for k, u, a in ((1.0, 3.0, True), (2.0, 2.0, False), (4.0, 5.0, True))
    ]
    s = study["table2c_summary"](rows)
    assert s["max_element_error_known_median"] == 2.0
    assert s["max_element_error_unknown_median"] == 3.0
    assert s["unknown_over_known"] == 1.5 and s["target_met"]
    assert s["adequate_unknown_fraction"] == pytest.approx(2 / 3)


@pytest.mark.slow  # 6 posteriors: ~3 min
def test_table2c_unknown_noise_within_1p5_of_known(study):
    # Table 2(c): seed 4-dof, 240 lines 0.5-120 Hz, 1 % range noise. The known-noise
    # posterior is the limit (per-element sd 0.5-2 N s/m); the target is issue 12's.
    # Measured 2026-12-21 (seeds 0-2): noise=None 1.65 (1.21-2.31) N s/m against 1.68
    # (1.19-2.28) known, 0.98x, the absolute model chosen on every seed; DSM 38.5.
    s = study["table2c"]((0, 1, 2))
    assert s["max_element_error_unknown_median"] <= 1.5 * s["max_element_error_known_median"]
    assert s["noise_models_unknown"] == ["absolute"]  # the range reading is absolute noise


@pytest.mark.slow
def test_bayes_vs_dsm_quick(tmp_path, study):
    pytest.importorskip("matplotlib")
    study["main"](["--out", str(tmp_path), "--quick"])
    res = json.loads((tmp_path / "bayes_vs_dsm.json").read_text())
    assert (tmp_path / "bayes_vs_dsm.png").read_bytes()[:4] == b"\x89PNG"
    assert set(res["readings"]) == {"line", "range", "global"}
    for levels in res["readings"].values():
        assert set(levels) == {"0.01%", "0.1%", "1%"}
        for lvl in levels.values():
            for m in ("dsm", "tsvd", "tikhonov", "post_dsm", "post_frf", "post_frf_unknown"):
                assert 0 <= lvl[m]["median"] <= lvl[m]["max"]
            for lik in ("frf", "dsm", "frf_unknown"):
                assert 0 <= lvl[f"coverage_{lik}"] <= 1
    t2 = res["table2c_unknown_noise"]
    assert t2["unknown_over_known"] == pytest.approx(
        t2["max_element_error_unknown_median"] / t2["max_element_error_known_median"]
    )
    cv = res["conventional"]
    assert cv["n_systems"] == 2 and max(cv["proportional_control"].values()) < 1e-10
    assert all(v["min"] <= v["median"] <= v["max"] for v in cv["methods"].values())
