"""FRFData keeps coherence and the number of averages where a file carries them (issue 12)."""

import dataclasses

import numpy as np
import pytest

import bayesdsm.io as bio


def _data(rng, **kw):
    f = np.linspace(1.0, 50.0, 20)
    H = rng.standard_normal((20, 2, 3)) + 1j * rng.standard_normal((20, 2, 3))
    return bio.FRFData(
        H,
        f,
        "mobility",
        [(4, "+Z"), (9, "-X")],
        ["1:+Z", "4:+Z", (2, "+Y")],
        np.zeros((2, 3), bool),
        {},
        **kw,
    )


def test_defaults_are_none_and_survive_conversion(rng):
    data = _data(rng)
    assert data.coherence is None and data.n_averages is None
    full = _data(rng, coherence=np.full((20, 2), 0.9), n_averages=16)
    conv = full.to("receptance")
    assert conv.n_averages == 16
    np.testing.assert_array_equal(conv.coherence, full.coherence)


def test_netcdf_round_trip_keeps_them(rng, tmp_path):
    coh = rng.random((20, 2))
    data = _data(rng, coherence=coh, n_averages=3)
    bio.write_netcdf(data, tmp_path / "a.nc")
    back = bio.read_netcdf(tmp_path / "a.nc")
    np.testing.assert_array_equal(back.coherence, coh)
    assert back.n_averages == 3
    bio.write_netcdf(_data(rng), tmp_path / "b.nc")  # a file without them reads as None
    plain = bio.read_netcdf(tmp_path / "b.nc")
    assert plain.coherence is None and plain.n_averages is None


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"coherence": np.full((20, 3), 0.5)}, "coherence"),
        ({"coherence": np.full((20, 2), 1.1)}, "coherence"),
        ({"coherence": np.full((20, 2), np.nan)}, "coherence"),
        ({"n_averages": 0}, "n_averages"),
        ({"n_averages": 2.5}, "n_averages"),
        ({"n_averages": True}, "n_averages"),
    ],
)
def test_bad_fields_raise_naming_them(rng, kw, match):
    with pytest.raises(ValueError, match=match):
        _data(rng, **kw)


def test_replace_keeps_the_checks(rng):
    data = _data(rng, n_averages=4)
    with pytest.raises(ValueError, match="n_averages"):
        dataclasses.replace(data, n_averages=-1)
