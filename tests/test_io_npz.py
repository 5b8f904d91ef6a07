"""bayesdsm.io.read_npz: a bare FRF matrix in an .npz."""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import io as bio

F = np.linspace(1.0, 50.0, 20)
H = bd.seed_4dof().frf(F, "mobility")


def test_round_trip_is_exact(tmp_path):
    path = tmp_path / "frf.npz"
    np.savez(path, H=H, freqs=F, kind="mobility")
    Hr, f, kind = bio.read_npz(path)
    np.testing.assert_array_equal(Hr, H)
    np.testing.assert_array_equal(f, F)
    assert kind == "mobility"
    np.savez(path, H=H, freqs=F)
    assert bio.read_npz(str(path))[2] == "receptance"


def test_bad_files_are_refused_naming_the_path(tmp_path):
    with pytest.raises(ValueError, match="path: no such file"):
        bio.read_npz(tmp_path / "missing.npz")
    with pytest.raises(TypeError, match="path must be a str or os.PathLike"):
        bio.read_npz(42)
    only_h = tmp_path / "h.npz"
    np.savez(only_h, H=H)
    with pytest.raises(ValueError, match=r"'h.npz' has no array\(s\) \['freqs'\]"):
        bio.read_npz(only_h)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"PK\x03\x04 not a zip archive" * 4)
    with pytest.raises(ValueError, match="'garbage.npz' is not a readable .npz file"):
        bio.read_npz(garbage)
    pickled = tmp_path / "obj.npz"
    np.savez(pickled, H=np.array([{"a": 1}], dtype=object), freqs=F)
    with pytest.raises(ValueError, match="'obj.npz' is not a readable .npz file"):
        bio.read_npz(pickled)
    single = tmp_path / "one.npz"
    with single.open("wb") as fh:
        np.save(fh, H)
    with pytest.raises(ValueError, match="'one.npz' is not a readable .npz file: it holds one array"):
        bio.read_npz(single)
