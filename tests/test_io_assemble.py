"""Assembly of FRF matrices from single-element records; truth: a symmetric 4-dof system."""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import io as bio

F = np.linspace(2.0, 60.0, 40)
SYS = bd.seed_4dof()
H_TRUE = SYS.frf(F)  # (40, 4, 4), symmetric: H_ij = H_ji


def rec(i, j, f=F, kind="receptance", H=None, src=None, dirs=("+Z", "+Z")):
    """Record H(node i+1, node j+1) of the system (nodes are 1-based point ids)."""
    H = SYS.frf(f)[:, i, j] if H is None else H
    return bio.FRFRecord(
        f, H, kind, (i + 1, dirs[0]), (j + 1, dirs[1]), source=src or f"FRF {i + 1}-{j + 1}"
    )


def all_records():
    return [rec(i, j) for i in range(4) for j in range(4)]


def test_full_matrix_is_copied_exactly():
    data = bio.assemble(all_records(), rows=[1, 2, 3, 4], cols=[1, 2, 3, 4])
    np.testing.assert_array_equal(data.H, H_TRUE)
    np.testing.assert_array_equal(data.freqs, F)
    assert not data.reciprocal.any() and data.kind == "receptance"
    H, f, md = data  # unpacks as (H, freqs, metadata)
    assert H.shape == (40, 4, 4) and md["reciprocity_filled"] == []
    assert {e["via"] for e in md["elements"]} == {"measured"}


def test_subset_and_order_by_point_id():
    H, _, _ = bio.assemble(all_records(), rows=[3, 1], cols=["2:+Z"])
    np.testing.assert_array_equal(H[:, :, 0], H_TRUE[:, [2, 0], 1])


def test_reciprocity_only_when_allowed():
    upper = [rec(i, j) for i in range(3) for j in range(i, 3)]
    with pytest.raises(
        ValueError,
        match=r"no record for H\(2:\+Z,1:\+Z\), H\(3:\+Z,1:\+Z\), "
        r"H\(3:\+Z,2:\+Z\); reciprocity=True would fill",
    ):
        bio.assemble(upper, rows=[1, 2, 3], cols=[1, 2, 3])
    data = bio.assemble(upper, rows=[1, 2, 3], cols=[1, 2, 3], reciprocity=True)
    lower = np.tril_indices(3, -1)
    # filled elements are exact copies of the measured transposes
    np.testing.assert_array_equal(data.H[:, lower[0], lower[1]], H_TRUE[:, lower[1], lower[0]])
    upper_idx = np.triu_indices(3)
    np.testing.assert_array_equal(
        data.H[:, upper_idx[0], upper_idx[1]], H_TRUE[:, upper_idx[0], upper_idx[1]]
    )
    np.testing.assert_array_equal(data.reciprocal, np.tril(np.ones((3, 3), dtype=bool), -1))
    assert data.metadata["reciprocity_filled"] == [
        "H(2:+Z,1:+Z) from H(1:+Z,2:+Z)", "H(3:+Z,1:+Z) from H(1:+Z,3:+Z)",
        "H(3:+Z,2:+Z) from H(2:+Z,3:+Z)"]  # fmt: skip
    # measured elements are never replaced by their transpose
    skew = [*upper, rec(1, 0, H=2 * H_TRUE[:, 1, 0])]
    data = bio.assemble(skew, rows=[1, 2], cols=[1, 2], reciprocity=True)
    np.testing.assert_array_equal(data.H[:, 1, 0], 2 * H_TRUE[:, 1, 0])
    assert not data.reciprocal.any()


def test_unfillable_matrix_names_the_missing_elements():
    with pytest.raises(ValueError, match=r"no record for H\(1:\+Z,4:\+Z\)$"):
        bio.assemble([rec(0, 0), rec(1, 3)], rows=[1], cols=[1, 4])
    with pytest.raises(ValueError, match=r"point 7 is in no record"):
        bio.assemble(all_records(), rows=[7], cols=[1])


def test_duplicates():
    recs = [*all_records(), rec(0, 1, H=3 * H_TRUE[:, 0, 1], src="second")]
    with pytest.raises(
        ValueError, match=r"measured more than once: H\(1:\+Z,2:\+Z\) in 'FRF 1-2', 'second'"
    ):
        bio.assemble(recs, rows=[1], cols=[2])
    data = bio.assemble(recs, rows=[1], cols=[2], duplicates="first")
    np.testing.assert_array_equal(data.H[:, 0, 0], H_TRUE[:, 0, 1])
    assert data.metadata["elements"][0]["alternatives"] == ["second"]


def test_frequency_grids_must_match():
    f2 = np.r_[F, F[-1] + (F[1] - F[0]) * np.arange(1, 41)]  # the same lines, and more
    a, b = rec(0, 0), rec(0, 1, f=f2)
    with pytest.raises(ValueError, match=r"do not share a frequency grid.*pass band=\(2, 60\)"):
        bio.assemble([a, b], rows=[1], cols=[1, 2])
    H, f, md = bio.assemble([a, b], rows=[1], cols=[1, 2], band=(2.0, 60.0))
    np.testing.assert_array_equal(f, F)
    np.testing.assert_array_equal(H[:, 0, 1], H_TRUE[:, 0, 1])
    assert md["band"] == [2.0, 60.0]
    shifted = rec(0, 1, f=F + 0.25)
    with pytest.raises(ValueError, match="no interpolation is done") as err:
        bio.assemble([a, shifted], rows=[1], cols=[1, 2])
    assert "pass band" not in str(err.value)  # no band makes these lines coincide


def test_kinds_are_converted_only_on_request():
    w2 = (2 * np.pi * F) ** 2
    acc = rec(0, 1, kind="accelerance", H=-w2 * H_TRUE[:, 0, 1])
    with pytest.raises(ValueError, match="records mix kinds"):
        bio.assemble([rec(0, 0), acc], rows=[1], cols=[1, 2])
    H, _, md = bio.assemble([rec(0, 0), acc], rows=[1], cols=[1, 2], kind="receptance")
    # one division by (jω)²: a few ulps
    np.testing.assert_allclose(H[:, 0, :], H_TRUE[:, 0, :2], rtol=1e-14)
    assert any("accelerance -> receptance" in a for a in md["elements"][1]["applied"])


def test_directions_must_be_named_when_ambiguous():
    flipped = rec(0, 1, H=-H_TRUE[:, 0, 1], dirs=("+Z", "-Z"))
    recs = [rec(0, 0), rec(0, 1), flipped]
    with pytest.raises(ValueError, match=r"point 2 appears with directions \['\+Z', '-Z'\]"):
        bio.assemble(recs, rows=[1], cols=[2])
    H, _, _ = bio.assemble(recs, rows=[1], cols=["2:-Z"])
    np.testing.assert_array_equal(H[:, 0, 0], -H_TRUE[:, 0, 1])


def test_differences_are_reported():
    a = bio.FRFRecord(
        F,
        H_TRUE[:, 0, 0],
        "receptance",
        (1, "+Z"),
        (1, "+Z"),
        acquisition=bio.Acquisition(span_hz=800.0, averages=3, run="Run 1"),
    )
    b = bio.FRFRecord(
        F,
        H_TRUE[:, 0, 1],
        "receptance",
        (1, "+Z"),
        (2, "+Z"),
        acquisition=bio.Acquisition(span_hz=1600.0, averages=3, run="Run 2"),
    )
    md = bio.assemble([a, b], rows=[1], cols=[1, 2]).metadata
    assert set(md["differences"]) == {"span_hz"}  # runs differ by nature, averages agree
    assert md["differences"]["span_hz"] == [
        {"value": 800.0, "elements": ["H(1:+Z,1:+Z)"]},
        {"value": 1600.0, "elements": ["H(1:+Z,2:+Z)"]},
    ]
    assert any("differ in span_hz" in n for n in md["notes"])


@pytest.mark.parametrize(
    ("kw", "exc", "match"),
    [
        (dict(records=[]), TypeError, "records must be"),
        (dict(rows=[]), ValueError, "rows must not be empty"),
        (dict(rows=[1, 1]), ValueError, "rows must not repeat"),
        (dict(cols=[1.5]), TypeError, "cols must be a Dof"),
        (dict(duplicates="last"), ValueError, "duplicates must be one of"),
        (dict(reciprocity="yes"), TypeError, "reciprocity must be a bool"),
        (dict(band=(5, 1)), ValueError, "band must satisfy"),
        (dict(band=(100, 200)), ValueError, "keeps no line"),
        (dict(kind="strain"), ValueError, "kind must be one of"),
    ],
)
def test_bad_arguments(kw, exc, match):
    args = dict(records=all_records(), rows=[1], cols=[1]) | kw
    with pytest.raises(exc, match=match):
        bio.assemble(args.pop("records"), **args)
