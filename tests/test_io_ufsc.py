"""The UFSC beam exports (Simcenter Testlab, MIT, lucas-schroeder/Master_program_UFSC).

The data live beside the repository, in ``../shared/data/ufsc-beam`` (never copied into
it); every test here is skipped when that folder is absent. ``BAYESDSM_DATA`` may point
at another ``data`` folder. Expected values are read from the files' own text (file
names, header lines, data lines), not from this package's output.
"""

import os
from pathlib import Path

import numpy as np
import pytest

from bayesdsm import io as bio


def _data_dir() -> Path | None:
    here = Path(__file__).resolve()
    roots = [Path(os.environ["BAYESDSM_DATA"])] if os.environ.get("BAYESDSM_DATA") else []
    # repo/tests/this.py -> repo/../shared/data (a worktree one level deeper: ../../shared)
    roots += [p / "shared" / "data" for p in here.parents[2:4]]
    candidates = [r / "ufsc-beam" for r in roots]
    return next((c for c in candidates if (c / "hammer").is_dir()), None)


DATA = _data_dir()
pytestmark = pytest.mark.skipif(DATA is None, reason="UFSC beam data (../shared/data/ufsc-beam) absent")
MEASURED = [p for p in range(1, 34) if p not in (1, 17, 18)]  # README: 1, 17, 18 not measured


@pytest.fixture(scope="module")
def hammer():
    return bio.read(DATA / "hammer")


@pytest.fixture(scope="module")
def shaker():
    return bio.read(DATA / "shaker")


def _name_ids(rec):
    """(response, reference) from the file name ``FRF r-c.txt``."""
    r, c = Path(rec.source).stem.split()[1].split("-")
    return int(r), int(c)


def test_files_and_point_ids(hammer, shaker):
    assert len(hammer) == 30 and len(shaker) == 30
    for rec in hammer + shaker:
        assert (rec.response.node, rec.reference.node) == _name_ids(rec)
    assert sorted(r.reference.node for r in hammer) == MEASURED
    assert {r.response.node for r in hammer} == {3}
    assert sorted(r.response.node for r in shaker) == MEASURED
    assert {r.reference.node for r in shaker} == {2}


def test_direction_signs(hammer, shaker):
    """Hammer: -Z / -Z everywhere (factor +1). Shaker: +Z / +Z but the driving point 2-2,
    whose response is -Z (factor -1)."""
    assert {(r.acquisition.response_direction, r.acquisition.reference_direction) for r in hammer} == {
        ("-Z", "-Z")}  # fmt: skip
    assert all(r.metadata["direction_factor"] == 1.0 for r in hammer)
    flipped = [r for r in shaker if r.metadata["direction_factor"] == -1.0]
    assert [_name_ids(r) for r in flipped] == [(2, 2)]
    assert flipped[0].acquisition.response_direction == "-Z"
    assert flipped[0].acquisition.driving_point
    assert all(r.response.direction == "+Z" == r.reference.direction for r in hammer + shaker)


def test_units_and_lines(hammer, shaker):
    rec = next(r for r in hammer if _name_ids(r) == (3, 2))
    # data line of FRF 3-2.txt at 1 Hz: 5.574781858e-02, -1.599218788e-02 (g/N)
    assert rec.freqs[0] == 1.0 and rec.H[0] == pytest.approx(
        9.80665 * (5.574781858e-02 - 1.599218788e-02j), rel=1e-15
    )
    assert rec.kind == "accelerance" and rec.metadata["source_unit"] == "g/N"
    assert all(r.freqs.size == 800 and r.freqs[-1] == 800.0 for r in hammer)  # span 800 Hz of 0-1024
    assert all(r.freqs.size == 1600 and r.freqs[-1] == 1600.0 for r in shaker)  # span 1600 of 0-2048
    assert any("dropped 224 line(s) above the analysis span of 800 Hz" in n for n in rec.notes)
    dp = next(r for r in shaker if _name_ids(r) == (2, 2))
    np.testing.assert_allclose(dp.to("receptance").H, dp.H / -((2 * np.pi * dp.freqs) ** 2), rtol=1e-15)


def test_headers_differ_between_the_tests(hammer, shaker):
    h, s = hammer[0].acquisition, shaker[0].acquisition
    assert (h.span_hz, h.sample_rate_hz, h.averages) == (800.0, 2048.0, 3)
    assert (s.span_hz, s.sample_rate_hz, s.averages) == (1600.0, 4096.0, 30)
    assert (h.reference_window.type, h.response_window.type) == ("Force*Exponential", "Exponential")
    assert (s.reference_window.type, s.response_window.type) == ("Hanning", "Hanning")
    # same force transducer (sn 21697), two different sensitivities: 22.7 and 11.24 mV/N
    assert h.reference_transducer == s.reference_transducer == "21697"
    assert (h.reference_sensitivity, s.reference_sensitivity) == (
        pytest.approx(0.0227),
        pytest.approx(0.01124),
    )


def test_row_and_column(hammer, shaker):
    row = bio.assemble(hammer, rows=[3], cols=MEASURED)
    col = bio.assemble(shaker, rows=MEASURED, cols=[2])
    assert row.H.shape == (800, 1, 30) and col.H.shape == (1600, 30, 1)


def test_two_by_two(hammer, shaker):
    both = hammer + shaker
    with pytest.raises(ValueError, match=r"no record for H\(2:\+Z,3:\+Z\); reciprocity=True would fill"):
        bio.assemble(both, rows=[2, 3], cols=[2, 3])
    with pytest.raises(
        ValueError, match=r"H\(3:\+Z,2:\+Z\) in .*hammer/FRF 3-2.txt', .*shaker/FRF 3-2.txt'"
    ):
        bio.assemble(both, rows=[2, 3], cols=[2, 3], reciprocity=True)
    with pytest.raises(ValueError, match=r"do not share a frequency grid.*pass band=\(1, 800\)"):
        bio.assemble(both, rows=[2, 3], cols=[2, 3], reciprocity=True, duplicates="first")
    data = bio.assemble(
        both, rows=[2, 3], cols=[2, 3], reciprocity=True, duplicates="first", band=(1, 800)
    )
    src = {(e["row"], e["col"]): (Path(e["source"]).parent.name, Path(e["source"]).name)
           for e in data.metadata["elements"]}  # fmt: skip
    assert src == {
        ("2:+Z", "2:+Z"): ("shaker", "FRF 2-2.txt"),
        ("2:+Z", "3:+Z"): ("hammer", "FRF 3-2.txt"),
        ("3:+Z", "2:+Z"): ("hammer", "FRF 3-2.txt"),
        ("3:+Z", "3:+Z"): ("hammer", "FRF 3-3.txt"),
    }
    np.testing.assert_array_equal(data.reciprocal, [[False, True], [False, False]])
    np.testing.assert_array_equal(data.H[:, 0, 1], data.H[:, 1, 0])
    assert data.H.shape == (800, 2, 2)
    diff = data.metadata["differences"]
    assert {"span_hz", "sample_rate_hz", "averages", "reference_window", "response_window",
            "reference_sensitivity"} <= set(diff)  # fmt: skip
    assert any("driving point looks active" in n for n in data.metadata["notes"])  # 2-2 with -Z x +Z
    # without the shaker's duplicate, H(3, 2) can come only from the hammer, unambiguously
    only = [r for r in both if _name_ids(r) != (3, 2) or "hammer" in r.source]
    again = bio.assemble(only, rows=[2, 3], cols=[2, 3], reciprocity=True, band=(1, 800))
    np.testing.assert_array_equal(again.H, data.H)


def test_real_data_roundtrips(hammer, tmp_path):
    row = bio.assemble(hammer, rows=[3], cols=MEASURED)
    bio.write_netcdf(row, tmp_path / "row.nc")
    back = bio.read_netcdf(tmp_path / "row.nc")
    assert back.H.tobytes() == row.H.tobytes() and back.metadata == row.metadata
    recs = back.records()  # what the file says about each element comes back typed
    assert recs[0].acquisition == hammer[0].acquisition and recs[0].source == hammer[0].source
    bio.write_uff(hammer[:3], tmp_path / "h.uff")
    for a, b in zip(hammer[:3], bio.read_uff(tmp_path / "h.uff"), strict=True):
        assert a.H.tobytes() == b.H.tobytes() and (a.response, a.reference) == (b.response, b.reference)
