"""Smoke run of studies/table2.py --quick, checked against properties known in advance."""

import json
import runpy
from pathlib import Path

import numpy as np
import pytest

import bayesdsm as bd

pytest.importorskip("matplotlib")

STUDY = Path(__file__).resolve().parents[1] / "studies" / "table2.py"


@pytest.mark.slow
def test_table2_quick(tmp_path):
    mod = runpy.run_path(str(STUDY), run_name="study")
    mod["main"](["--out", str(tmp_path), "--quick"])
    res = json.loads((tmp_path / "table2.json").read_text())
    pngs = sorted(tmp_path.glob("*.png"))
    assert len(pngs) == 3 and all(p.read_bytes()[:4] == b"\x89PNG" for p in pngs)
    C0 = bd.seed_4dof().C
    np.testing.assert_array_equal(np.array(res["C_true"]), C0)
    for lv, T2 in res["table2"].items():
        err = np.linalg.norm(np.array(T2) - C0) / np.linalg.norm(C0)
        assert res["paper_errors_vs_exact_C"][lv] == pytest.approx(err, rel=1e-12)
    for c in res["configs"]:
        for s in c["levels"].values():
            pct = np.array(s["table2_percentile"])
            assert pct.shape == (4, 4) and np.all((pct >= 0) & (pct <= 100))
            assert s["error_p05"] <= s["error_median"] <= s["error_p95"]
            assert np.all(np.array(s["p05"]) <= np.array(s["p95"]))
        # 'line' reading at 0.01-0.1 %: linear regime (second-order terms ~ ‖S δH‖ ≲ 1e-3
        # · κ-weighted, a few %), so the median error grows 10x per decade of level. The
        # median of 200 draws of an error with relative spread ~0.3 has relative SE
        # ~1.25·0.3/sqrt(200) = 2.7 %; log10 of a ratio of two: 0.017; bound 5 of them.
        if c["reading"] == "line":
            assert abs(c["error_slope_1e-4_to_1e-3"] - 1) < 0.085
