"""Smoke run of studies/ufsc_beam.py on the UFSC beam files (skipped when they are absent).

Checks invariants, not printed values: a sign flip complements the passive fraction; a
reduced matrix of a passive modal model has L(ω) = Imag H⁻¹ PSD on every line; leakage
only broadens a peak and vanishes for a heavily damped mode.
"""

import json
import runpy
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "ufsc_beam.py"
DATA = [p for p in (ROOT.parent / "shared/data/ufsc-beam", ROOT.parents[1] / "shared/data/ufsc-beam")
        if (p / "hammer").is_dir()]


@pytest.fixture(scope="module")
def study():
    return runpy.run_path(str(STUDY), run_name="study")


def test_hanning_leakage_only_broadens(study):
    sig, app = study["hanning_table"](1.0)
    # leakage convolves the FRF with a positive kernel: a peak can only get wider
    assert np.all(app >= sig * (1 - 1e-3))
    assert np.all(np.diff(app) > 0)
    # a mode whose half-power bandwidth (sigma/pi = 64 Hz) dwarfs the 1 Hz kernel is unbiased
    # to within the kernel's second moment relative to the bandwidth (< 1 %)
    assert app[sig > 200][0] == pytest.approx(sig[sig > 200][0], rel=0.01)


@pytest.mark.skipif(not DATA, reason="UFSC beam data not present")
def test_study_quick(study, tmp_path):
    study["main"](["--out", str(tmp_path), "--quick", "--data", str(DATA[0])])
    res = json.loads((tmp_path / "ufsc_beam.json").read_text())
    assert (tmp_path / "ufsc_beam.md").read_text().startswith("# UFSC beam")
    for png in (tmp_path / "ufsc_beam").glob("*.png"):
        assert png.read_bytes()[:4] == b"\x89PNG"
        assert png.stat().st_size < 300_000
    p = res["signs"]["driving_point_passive_fraction"]
    # applying the -1 label negates Imag on every line (no line is exactly 0)
    assert p["shaker_H22_as_exported"] + p["shaker_H22_labels_applied"] == pytest.approx(1.0, abs=1e-12)
    # a reduced receptance of a passive modal model (sigma_r > 0) has L = -H^-1 Imag(H) H^-H PSD
    model = res["dsm_2x2"]["hammer modal model (consistent, passive by construction)"]
    assert model["1-800 Hz"]["fraction_lines_L_not_psd"] == 0.0
    assert all(s > 0 for s in res["fits"]["hammer"]["sigma_per_s"])
    # the window shift of the hammer test: tau from the header (100 % of a 1 s record)
    assert res["cross_prediction"]["window"]["tau_s"] == pytest.approx(1.0)


def _two_modes(f, fr=(40.0, 90.0), zeta=(0.01, 0.004), psi=((1.0, -0.5, 2.0), (0.3, 0.8, -1.0))):
    """Noise-free accelerance of 2 real modes on 3 elements (exactly the study's model)."""
    w = 2 * np.pi * f
    wr = 2 * np.pi * np.array(fr)
    D = 1 / (wr[None] ** 2 - w[:, None] ** 2 + 2j * np.array(zeta)[None] * wr[None] * w[:, None])
    return -(w**2)[:, None] * (D @ np.array(psi))


def test_fit_modes_exact_on_its_own_model(study):
    f = np.arange(1.0, 200.0)
    A = _two_modes(f)
    fit = study["fit_modes"](f, A, np.array([41.0, 89.0]), 100)
    # noise-free data of the model class: the least-squares optimum is the truth
    np.testing.assert_allclose(fit["f"], [40.0, 90.0], rtol=1e-7)
    np.testing.assert_allclose(fit["zeta"], [0.01, 0.004], rtol=1e-5)
    np.testing.assert_allclose(fit["psi"], [[1.0, -0.5, 2.0], [0.3, 0.8, -1.0]], rtol=1e-5, atol=1e-9)
    assert fit["rel_residual"] < 1e-7


def test_local_poles_exact_for_one_mode(study):
    # the Levy equation A (W² + 2jσω) + ω²ψ = A ω² holds exactly for one mode without residuals
    f = np.arange(30.0, 50.0, 0.5)
    A = _two_modes(f, fr=(40.0,), zeta=(0.01,), psi=((1.0, -2.0),))
    np.testing.assert_allclose(study["local_poles"](f, A, 40.0), 40.0, rtol=1e-10)


def test_predict_column_first_order_shift(study):
    # one mode, phi = 1 at the drive: a stiffness k moves W² by k phi², exactly (one mode)
    f = np.arange(1.0, 100.0)
    model = {"phi": np.array([[1.0, 0.5]]), "f": np.array([40.0]), "zeta": np.array([0.01]),
             "sigma": np.array([2 * np.pi * 40.0 * 0.01])}
    k = 2e3
    got = study["predict_column"](model, f, [2, 3], drive=2, fixed=3, k_drive=k)
    W2 = (2 * np.pi * 40.0) ** 2 + k
    w = 2 * np.pi * f
    D = 1 / (W2 - w**2 + 2j * model["sigma"][0] * w)
    want = -(w**2)[:, None] * D[:, None] * np.array([1.0, 0.5])[None]
    np.testing.assert_allclose(got, want, rtol=1e-12)
