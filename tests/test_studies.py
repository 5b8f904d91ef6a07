"""Smoke runs of the table1 and variance_svd studies, checked against analytic truth."""

import json
import runpy
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

STUDIES = Path(__file__).resolve().parents[1] / "studies"


def _run(name, tmp_path, *extra):
    mod = runpy.run_path(str(STUDIES / f"{name}.py"), run_name="study")
    mod["main"](["--out", str(tmp_path), *extra])
    out = json.loads((tmp_path / f"{name}.json").read_text())
    for png in tmp_path.glob("*.png"):
        assert png.read_bytes()[:4] == b"\x89PNG"
    return out


def test_table1(tmp_path):
    res = _run("table1", tmp_path)
    cands = res["candidates"]
    for c in cands.values():
        # two independent constructions of C agree to round-off
        assert c["closed_form_vs_package_max_abs"] < 1e-12
        # the undamped closed form sqrt(2k/m)/2pi; 2 % damping shifts the minimum by
        # O(zeta^2) relative (~0.04 %, 0.03 Hz), the grid step is 5 mHz
        assert c["limiting_frequency_hz"] == pytest.approx(
            c["limiting_frequency_closed_form_hz"], abs=0.1
        )
    # C scales with zeta*sqrt(k*m): the stated set is exactly sqrt(2) x the k*m = 1e5 set
    stated, pref = cands["stated: k=2e5, m=1, zeta=2%"], cands["k*m=1e5: k=1e5, m=1, zeta=2%"]
    np.testing.assert_allclose(
        np.array(stated["C"]), np.sqrt(2) * np.array(pref["C"]), rtol=1e-12, atol=1e-12
    )
    assert pref["reproduces_table1_to_rounding"] and not stated["reproduces_table1_to_rounding"]
    lo, hi = res["table1_scale"]["s_interval_reproducing_table1_to_rounding"]
    assert lo <= 0.02 * np.sqrt(1e5) <= hi


def test_variance_svd_quick(tmp_path):
    res = _run("variance_svd", tmp_path, "--quick")
    ws, rm = res["weakest_singular_values"], res["fig9_10_reduced_model"]
    # ||Imag dS||_F <= ||dS||_F <= ||S||_2^2 ||E||_F to first order, and the MC RMS of
    # ||E||_F is r||H||_F: the error/bound ratio is <= 1 up to second-order terms (~r*kappa)
    assert ws["ratio_e_to_bound"]["max"] <= 1.0
    assert rm["eq4_in_study_matches_bayesdsm_dsm"] < 1e-10
    assert rm["limiting_frequency_hz_noise_free_fine_grid"] == pytest.approx(
        rm["limiting_frequency_closed_form_hz"], abs=0.1
    )
    # first-order split of dS reproduces the exact inverse's perturbation (second order ~ r*kappa)
    assert res["weakest_singular_values"]["first_order_check_rel_diff"] < 0.1
