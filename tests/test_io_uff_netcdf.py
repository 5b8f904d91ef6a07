"""UFF 58 and netCDF round trips: binary UFF and netCDF bit-exact, ASCII UFF to its digits."""

import numpy as np
import pytest

from bayesdsm import io as bio


def random_records(rng, n_freq=37):
    """Records of each kind and several directions on an uneven grid of arbitrary floats."""
    f = np.cumsum(rng.uniform(0.1, 3.0, n_freq))
    dofs = [(1, "+Z"), (12, "-Z"), (7, "+X"), (3, "-RY")]
    kinds = ["receptance", "mobility", "accelerance", "accelerance"]
    recs = []
    for n, kind in enumerate(kinds):
        H = rng.standard_normal(n_freq) * 10.0 ** rng.uniform(-8, 2, n_freq) + 1j * rng.standard_normal(
            n_freq
        )
        recs.append(bio.FRFRecord(f, H, kind, dofs[n], dofs[(n + 1) % 4], source=f"rec{n}"))
    return recs


def test_uff_binary_roundtrip_is_bit_exact(rng, tmp_path):
    recs = random_records(rng)
    p = tmp_path / "frf.uff"
    p.write_text("stale content that must be replaced")
    bio.write_uff(recs, p)
    back = bio.read_uff(p)
    assert len(back) == len(recs)
    for a, b in zip(recs, back, strict=True):
        np.testing.assert_array_equal(b.freqs, a.freqs)
        np.testing.assert_array_equal(b.H, a.H)
        assert (b.kind, b.response, b.reference) == (a.kind, a.response, a.reference)
        assert b.metadata["format"] == "uff58" and b.notes == []


def test_uff_ascii_roundtrip_to_format_precision(rng, tmp_path):
    recs = random_records(rng)
    p = tmp_path / "frf.unv"
    bio.write_uff(recs, p, binary=False)
    back = bio.read_uff(p)
    for a, b in zip(recs, back, strict=True):
        # abscissa E13.5: 6 significant digits, relative rounding <= 5e-6
        np.testing.assert_allclose(b.freqs, a.freqs, rtol=5e-6, atol=0)
        # ordinates E20.11: 12 significant digits, relative rounding <= 5e-12 per part
        np.testing.assert_allclose(b.H.real, a.H.real, rtol=5e-12, atol=0)
        np.testing.assert_allclose(b.H.imag, a.H.imag, rtol=5e-12, atol=0)
        assert (b.kind, b.response, b.reference) == (a.kind, a.response, a.reference)


def test_uff_read_is_dispatched_and_drops_zero_hz(tmp_path):
    f = np.array([0.0, 1.0, 2.0])
    # a record cannot hold 0 Hz, so write the dataset with pyuff directly
    import pyuff

    p = tmp_path / "z.uff"
    ds = {
        "type": 58, "binary": 0, "func_type": 4, "rsp_node": 5, "rsp_dir": 3, "ref_node": 2,
        "ref_dir": -3, "abscissa_spacing": 0, "x": f, "data": np.array([1 + 1j, 2 - 1j, 3j]),
        "abscissa_spec_data_type": 18, "ordinate_spec_data_type": 12, "orddenom_spec_data_type": 13,
        "ordinate_axis_units_lab": "g", "orddenom_axis_units_lab": "N",
    }  # fmt: skip
    pyuff.UFF(str(p)).write_sets([ds], mode="add")
    (rec,) = bio.read(p)
    np.testing.assert_array_equal(rec.freqs, [1.0, 2.0])
    np.testing.assert_array_equal(rec.H, np.array([2 - 1j, 3j]) * bio.G)  # g/N labels -> SI
    assert rec.reference == (2, "-Z") and rec.kind == "accelerance"
    assert any("0 Hz" in n for n in rec.notes)


def test_uff_errors(tmp_path, rng):
    with pytest.raises(ValueError, match="no such file"):
        bio.read_uff(tmp_path / "none.uff")
    with pytest.raises(TypeError, match="records must be"):
        bio.write_uff([], tmp_path / "x.uff")
    with pytest.raises(TypeError, match="binary must be a bool"):
        bio.write_uff(random_records(rng), tmp_path / "x.uff", binary=1)


def frf_data(rng):
    f = np.linspace(0.5, 300.0, 64)
    H = rng.standard_normal((64, 2, 3)) + 1j * rng.standard_normal((64, 2, 3))
    H[3, 0, 0] = complex(-0.0, 0.0)  # signed zeros must survive
    H[4, 1, 2] = complex(0.0, -0.0)
    rec = np.zeros((2, 3), dtype=bool)
    rec[1, 0] = True
    md = {"notes": ["a note", "é ü °"], "elements": [], "nested": {"x": [1, 2.5, None]}}
    return bio.FRFData(H, f, "mobility", [(4, "+Z"), (9, "-X")], ["1:+Z", "4:+Z", (2, "+Y")], rec, md)


def test_netcdf_roundtrip_is_lossless(rng, tmp_path):
    data = frf_data(rng)
    p = tmp_path / "frf.nc"
    bio.write_netcdf(data, p)
    back = bio.read_netcdf(p)
    assert back.H.tobytes() == data.H.tobytes()  # bit-equal, signed zeros included
    assert back.freqs.tobytes() == data.freqs.tobytes()
    assert back.kind == data.kind and back.rows == data.rows and back.cols == data.cols
    np.testing.assert_array_equal(back.reciprocal, data.reciprocal)
    assert back.metadata == data.metadata
    recs = bio.read(p)  # the dispatcher: one record per measured element
    assert len(recs) == 5 and all(r.kind == "mobility" for r in recs)
    assert (recs[0].response, recs[0].reference) == ((4, "+Z"), (1, "+Z"))


def test_netcdf_rejects_foreign_files(tmp_path, rng):
    import xarray as xr

    p = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", np.arange(3.0))}).to_netcdf(p, engine="h5netcdf")
    with pytest.raises(ValueError, match="not a bayesdsm FRF file"):
        bio.read_netcdf(p)
    with pytest.raises(TypeError, match="data must be an FRFData"):
        bio.write_netcdf(np.zeros(3), p)
    bad = frf_data(rng)
    object.__setattr__(bad, "metadata", {"x": object()})
    with pytest.raises(TypeError, match="JSON-serialisable"):
        bio.write_netcdf(bad, tmp_path / "bad.nc")


def test_frfdata_unpacks_and_converts(rng):
    data = frf_data(rng)
    H, f, md = data
    assert H is data.H and f is data.freqs and md is data.metadata
    rec = data.to("receptance")
    np.testing.assert_allclose(rec.H, data.H / (2j * np.pi * f)[:, None, None], rtol=1e-15)
    with pytest.raises(ValueError, match="one row Dof per output"):
        bio.FRFData(H, f, "mobility", [(4, "+Z")], data.cols, data.reciprocal)
