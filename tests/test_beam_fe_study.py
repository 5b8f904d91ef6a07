"""Smoke run of studies/beam_fe.py --quick, checked against physical truth."""

import json
import runpy
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

STUDY = Path(__file__).resolve().parents[1] / "studies" / "beam_fe.py"


def test_beam_fe_quick(tmp_path):
    runpy.run_path(str(STUDY), run_name="study")["main"](["--out", str(tmp_path), "--quick"])
    res = json.loads((tmp_path / "beam_fe.json").read_text())
    for name in ("beam_fe_spatial.png", "beam_fe_singular_values.png", "beam_fe_diagonal.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    short, long_ = res["short_record"], res["long_record"]
    # exact data of a passive structure: L = Imag H⁻¹ is PSD, so no diagonal goes negative,
    # and the damping identified from it is the reference itself
    assert short["exact"]["negative_diag_fraction_mean"] == 0.0
    assert short["exact"]["C_rel_error_mean"] == 0.0
    # the closed-form truncation agrees with direct quadrature of the dropped tail (the
    # study's trapezoid step bounds the difference by ~5e-3)
    assert res["leakage_closed_form_vs_quadrature_max_rel"] < 1e-2
    # the tail left outside the record decays as e^{-ζΩT}: 8x longer record, less leakage
    assert long_["leakage"]["C_rel_error_mean"] < short["leakage"]["C_rel_error_mean"]
    # a more damped beam decays within the same record: less leakage
    damped = res["damped_short_record"]
    assert damped["leakage"]["C_rel_error_mean"] < short["leakage"]["C_rel_error_mean"]
    # two independent implementations (testsim.leakage_model and the study's) of the
    # same truncation agree (both exact; the difference is eigen-solver round-off)
    agreement = short["testsim_vs_study_closed_form_max_rel"]
    assert agreement < 1e-6
