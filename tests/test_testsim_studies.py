"""Smoke runs of the testsim studies (slow: about a minute together under load)."""

import json
import runpy
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"


def _run(name, tmp_path):
    mod = runpy.run_path(str(STUDIES / f"{name}.py"), run_name="study")
    mod["main"](["--out", str(tmp_path), "--quick"])
    out = json.loads((tmp_path / f"{name}.json").read_text())
    pngs = list(tmp_path.glob("*.png"))
    assert pngs and all(p.read_bytes()[:4] == b"\x89PNG" for p in pngs)
    return out


@pytest.mark.slow
def test_leakage_study(tmp_path):
    res = _run("leakage", tmp_path)
    seed = res["seed_procedure"]
    # Without leakage L = ωC has a positive diagonal everywhere; with it, wide bands < 0.
    assert all(x == 0 for c in seed.values() for x in c["negative_fraction_without_leakage"])
    assert min(seed["seed_impulse_2048_to_2000"]["negative_fraction_with_leakage"]) > 0.3
    assert max(seed["seed_impulse_no_truncation"]["negative_fraction_with_leakage"]) == 0


@pytest.mark.slow
def test_impact_vs_random_study(tmp_path):
    res = _run("impact_vs_random", tmp_path)
    light = res["results"]["seed_6dof (C=5e-5 K)"]
    # Noise-free pseudo-random with whole periods is exact (round-off only).
    assert light["noise=0 lines=1600 pseudo_random"]["C_rel_frobenius_error"] < 1e-10
    # A short impact record of a lightly damped structure leaks far more than a long one.
    assert (
        light["noise=0 lines=200 impact"]["C_rel_frobenius_error"]
        > 100 * light["noise=0 lines=1600 impact"]["C_rel_frobenius_error"]
    )


@pytest.mark.slow
def test_window_damping_study(tmp_path):
    res = _run("window_damping", tmp_path)
    A = res["parts"]["A: seed_4dof, displacement"]["cases"]
    # Displacement measured, long record: DSM returns C + 2M/τ, its closed form.
    long = [c for c in A if c["record_length_s"] == 4.0 and c["tau_s"]]
    assert all(c["C_rel_error_vs_closed_form"] < 1e-3 for c in long)
    assert all(c["C_closed_form_rel_diff_vs_C_plus_2M_over_tau"] < 1e-12 for c in long)
