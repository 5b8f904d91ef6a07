"""Smoke run of studies/ufsc_beam.py on the UFSC beam files (skipped when they are absent).

Checks invariants of its JSON, not printed values: a sign flip complements the passive
fraction; a reduced matrix of a passive modal model has L(ω) = Imag H⁻¹ PSD on every
line; the leave-one-element-out ELPD against a recomputation from the misfit (real data).
The functions the study calls are tested in the package's tests (``test_modal_*.py``).
"""

import json
import runpy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "ufsc_beam.py"
DATA = [
    p
    for p in (ROOT.parent / "shared/data/ufsc-beam", ROOT.parents[1] / "shared/data/ufsc-beam")
    if (p / "hammer").is_dir()
]


@pytest.fixture(scope="module")
def study():
    return runpy.run_path(str(STUDY), run_name="study")


@pytest.fixture(scope="module")
def quick(study, tmp_path_factory):
    """One --quick run of the study on the real data: (output folder, its JSON)."""
    if not DATA:
        pytest.skip("UFSC beam data not present")
    out = tmp_path_factory.mktemp("ufsc")
    study["main"](["--out", str(out), "--quick", "--data", str(DATA[0])])
    return out, json.loads((out / "ufsc_beam.json").read_text())


@pytest.mark.slow  # the --quick run takes 3 min on an idle 2-core machine
def test_study_quick(quick):
    tmp_path, res = quick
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
    # the causes come from bayesdsm.compare_tests: the force cell's sign first (a gain
    # near -0.9 at the shaker's point 2), the report prints its table
    ct = res["compare_tests"]
    assert ct["causes"][0] == ["channel_gain", ["2+Z"]]
    assert -1.1 < ct["findings"][0]["estimate"]["gain"] < -0.7
    assert "## The causes by `bayesdsm.compare_tests`" in (tmp_path / "ufsc_beam.md").read_text()


@pytest.mark.slow  # the --quick run takes 3 min on an idle 2-core machine
def test_study_loeo(quick):
    _, res = quick
    cp = res["cross_prediction"]
    lo = cp["loeo"]
    steps = lo["steps"]
    # every step of the misfit table is scored, and the two window-reading-B variants
    assert set(cp["steps"]) <= set(steps)
    assert {k.split(" ")[0] for k in steps} == {"0", "1", "2", "3", "4", "5", "6", "4B", "5B"}
    n_el, n_line = lo["n_elements"], lo["n_lines"]
    assert n_el == 30
    for v in steps.values():
        assert len(v["elpd_per_element"]) == n_el
        assert v["elpd"] == pytest.approx(sum(v["elpd_per_element"]), rel=1e-12)
    ses = [v[k] for v in steps.values() for k in ("se_previous", "se_vs_step1") if k in v]
    ses += [v["se"] for v in lo["window_readings"].values() if isinstance(v, dict) and "se" in v]
    assert len(ses) == 8 + 7 + 6
    assert all(np.isfinite(x) and x > 0 for x in ses)
    # the sign fix gains clearly: > 4 SE
    s1 = steps["1 + shaker reference sign -Z"]
    assert s1["previous"].startswith("0 ")
    assert s1["delta_previous"] > 4 * s1["se_previous"] > 0
    # steps 0 and 1 fit nothing but the scale: recompute their LOEO ELPD from the misfit
    norm2 = lo["weighted_data_norm2"]
    for name in list(cp["steps"])[:2]:
        sse = np.array(steps[name]["sse_per_element"])
        # the per-element sums of |r|² add up to the misfit table's value
        assert np.sqrt(sse.sum() / norm2) == pytest.approx(cp["steps"][name], rel=1e-10)
        s2 = (sse.sum() - sse) / (n_line * (n_el - 1))  # ML scale without element j
        want = -n_line * np.log(np.pi * s2) - sse / s2
        np.testing.assert_allclose(steps[name]["elpd_per_element"], want, rtol=1e-10)
    # the free window shift is scored against both readings, with its fitted value
    wr = lo["window_readings"]
    assert np.isfinite(wr["step6_shift_full_data_per_s"])
    assert wr["step6_shift_folds_per_s"][0] <= wr["step6_shift_folds_per_s"][1]


def test_eig_halves_splits_each_walker_in_time(study):
    # Draws are pooled walker-major (draw = walker * n_steps + step). A largest
    # eigenvalue growing with the step (1 + t) and a constant smallest one (0.5) must give
    # medians of 1 + 2 and 1 + 7 for steps 0-4 and 5-9; a split by the pooled draw index
    # would mix walkers and give 5.5 for both halves.
    E, W, T = 2, 4, 10
    t = np.tile(np.arange(T), (E, W)).reshape(E, W * T).astype(float)
    a = np.zeros((E, W * T, 2, 2))
    a[..., 0, 0], a[..., 1, 1] = 0.5, 1.0 + t

    class Tree(dict):  # what _eig_halves reads of a DataTree: tree["posterior"][name].values, attrs
        attrs = {"n_walkers": W}

    idn = SimpleNamespace(idata=Tree(posterior={"C": SimpleNamespace(values=a)}))
    h = study["_eig_halves"](idn, "C")
    assert h["first"]["largest"][0] == pytest.approx(3.0)
    assert h["second"]["largest"][0] == pytest.approx(8.0)
    assert h["first"]["smallest"][0] == h["second"]["smallest"][0] == pytest.approx(0.5)
    line = study["_eig_line"]("s", "identify frf viscous", {"eig_halves": h})
    assert "smallest" in line and "(stable)" in line and "moves by x2.7" in line


def test_study_uses_the_public_api_only():
    # every bayesdsm name the study (and its report module) uses is public: no private
    # module, and each attribute of bd / bio / bm is in that module's __all__
    import ast

    import bayesdsm as bd
    import bayesdsm.io as bio
    import bayesdsm.modal as bm

    mods = {"bd": bd, "bio": bio, "bm": bm}
    for path in (STUDY, STUDY.parent / "_ufsc_report.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("bayesdsm"):
                assert not any(part.startswith("_") for part in node.module.split(".")), node.module
                assert not any(a.name.startswith("_") for a in node.names), node.module
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                if node.value.id in mods:
                    assert node.attr in mods[node.value.id].__all__, f"{node.value.id}.{node.attr}"
