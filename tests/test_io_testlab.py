"""Testlab ASCII reader and the ``read`` dispatcher, on small synthetic exports.

Truth: a passive 4-dof system (``seed_4dof``); its accelerance ``-ω² H`` is written in
g/N with chosen direction signs, the way Testlab exports it, and read back.
"""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import io as bio

G = 9.80665  # standard gravity, by definition
SYS = bd.seed_4dof()


def make_export(
    f,
    A_gN,
    *,
    resp=(3, "-Z"),
    ref=(2, "-Z"),
    span=800.0,
    unit="g/N",
    quantity="AccelerationOverForce",
    driving=None,
    extra=(),
):
    """A Testlab-like export: header lines key<TAB>value<TAB><TAB><TAB>, then f, re, im."""
    driving = int(resp == ref if driving is None else driving)
    lines = [
        ("Resolution", "1 Hz"),
        ("Span", f"{span:g} Hz"),
        ("Sample frequency", "2048 Hz"),
        ("Frequency resolution", "1 Hz"),
        ("X axis unit", "Hz"),
        ("Number of lines", str(len(f))),
        ("Y axis quantity", quantity),
        ("Y axis unit", unit),
        ("Reference actual sensitivity", "22.7 mV/N"),
        ("Reference transducer sn", "21697"),
        ("Reference DOF id", f"Point:{ref[0]}:{ref[1]}"),
        ("Reference point direction sign", ref[1][0]),
        ("Reference point direction", ref[1]),
        ("Reference point id node", str(ref[0])),
        ("Actual sensitivity", "9.71723 mV/g"),
        ("Transducer sn", "55876"),
        ("Cylinder offset", "0 \xb0"),
        ("User channel ID 3", ""),
        ("Driving point", str(driving)),
        ("DOF id", f"Point:{resp[0]}:{resp[1]}"),
        ("Point direction sign", resp[1][0]),
        ("Point direction", resp[1]),
        ("Point id node", str(resp[0])),
        ("Original run", "Run 7"),
        ("Original section", "Hammer_modal_analysis"),
        ("FRF estimation method", "H1"),
        ("Average type", "Linear average"),
        ("Number of averages", "3"),
        ("Reference number of windows", "2"),
        ("Reference window type", "Force*Exponential"),
        ("Reference window exponent", "100 %"),
        ("Reference window width", "5 %"),
        ("Reference window correction mode", "amplitude"),
        ("Window type", "Exponential"),
        ("Window exponent", "100 %"),
        ("Window correction mode", "amplitude"),
        ("Function class", "FRF"),
        *extra,
    ]
    head = "".join(f"{k}\t{val}\t\t\t\n" for k, val in lines)
    body = "".join(
        f"{x:25.15e}\t{a.real:25.15e}\t{a.imag:25.15e}\t\t\n" for x, a in zip(f, A_gN, strict=True)
    )
    return head + body


def write(path, text):
    path.write_bytes(text.encode("latin-1"))
    return path


F_ALL = np.arange(0.0, 1025.0)  # 0..1024 Hz, span 800 Hz, as in a 2048 Hz-sampled export
F_IN = F_ALL[1:801]


def accelerance(i, j, f):
    """Analytic accelerance -ω² H_ij in (m/s²)/N (0 at 0 Hz)."""
    w = 2 * np.pi * f
    H = np.zeros(f.size, dtype=complex)
    pos = f > 0
    H[pos] = SYS.frf(f[pos])[:, i, j]
    return -(w**2) * H


@pytest.fixture
def export(tmp_path):
    """FRF 3-2 with both directions -Z (product +1), as the hammer test exports it."""
    A = accelerance(2, 1, F_ALL)
    return write(tmp_path / "FRF 3-2.txt", make_export(F_ALL, A / G))


def test_lines_units_and_header(export):
    rec = bio.read_testlab(export)
    np.testing.assert_array_equal(rec.freqs, F_IN)  # 0 Hz and 801..1024 Hz dropped
    assert rec.kind == "accelerance"
    # 16 significant digits written: relative error <= 1e-15, times a few for the g factor
    np.testing.assert_allclose(rec.H, accelerance(2, 1, F_IN), rtol=1e-14)
    assert rec.response == (3, "+Z") and rec.reference == (2, "+Z")
    assert rec.metadata["unit_factor"] == G and rec.metadata["direction_factor"] == 1.0
    notes = " ".join(rec.notes)
    assert "dropped 1 line(s) at f <= 0 Hz" in notes and "dropped 224 line(s) above" in notes
    assert rec.header["Cylinder offset"] == "0 \xb0"  # latin-1 byte read, kept verbatim
    assert rec.header["User channel ID 3"] == ""
    acq = rec.acquisition
    assert (acq.method, acq.averages, acq.span_hz, acq.sample_rate_hz) == ("H1", 3, 800.0, 2048.0)
    assert acq.reference_window == bio.Window(
        "Force*Exponential",
        {"exponent_percent": 100.0, "width_percent": 5.0, "number_of_windows": 2.0},
        "amplitude",
    )
    assert acq.response_window.type == "Exponential"
    assert acq.reference_sensitivity == pytest.approx(22.7e-3, rel=1e-15)  # V/N
    assert acq.response_sensitivity == pytest.approx(9.71723e-3 / G, rel=1e-15)  # V/(m/s²)
    assert (acq.response_direction, acq.reference_direction) == ("-Z", "-Z")


def test_unit_factor_exact(tmp_path):
    """1 g/N read back is exactly 9.80665 (m/s²)/N."""
    f = np.array([0.0, 1.0, 2.0])
    p = write(tmp_path / "a.txt", make_export(f, np.array([0, 1 + 2j, -1j]), span=2))
    np.testing.assert_array_equal(bio.read_testlab(p).H, [G + 2j * G, -1j * G])


def test_direction_signs(tmp_path):
    """Response -Z, reference +Z: the exported numbers are -1 x the global (+Z/+Z) FRF."""
    A = accelerance(1, 1, F_ALL)
    p = write(tmp_path / "dp.txt", make_export(F_ALL, -A / G, resp=(2, "-Z"), ref=(2, "+Z"), driving=1))
    glob = bio.read_testlab(p)
    np.testing.assert_allclose(glob.H, A[1:801], rtol=1e-14)
    assert glob.metadata["direction_factor"] == -1.0
    assert glob.response == (2, "+Z") and glob.reference == (2, "+Z")
    assert glob.metadata["driving_point_passive_fraction"] == 1.0  # Imag A > 0 everywhere
    raw = bio.read_testlab(p, directions="as_measured")
    np.testing.assert_array_equal(raw.H, -glob.H)
    assert raw.response == (2, "-Z") and raw.reference == (2, "+Z")
    assert raw.metadata["driving_point_passive_fraction"] == 0.0
    assert any("driving point looks active" in n for n in raw.notes)


def test_kind_conversion_matches_the_system(export):
    """Accelerance in g/N -> receptance equals (K − ω²M + jωC)⁻¹ of the system."""
    rec = bio.read_testlab(export, kind="receptance")
    np.testing.assert_allclose(rec.H, SYS.frf(F_IN)[:, 2, 1], rtol=1e-13)
    assert rec.metadata["applied"][-1].startswith("converted accelerance -> receptance")
    mob = bio.read_testlab(export).to("mobility")
    np.testing.assert_allclose(mob.H, 2j * np.pi * F_IN * SYS.frf(F_IN)[:, 2, 1], rtol=1e-13)


def test_convert_kind_roundtrip(rng):
    f = np.linspace(1, 50, 7)
    H = rng.standard_normal((7, 2, 3)) + 1j * rng.standard_normal((7, 2, 3))
    w = 2 * np.pi * f[:, None, None]
    np.testing.assert_allclose(
        bio.convert_kind(H, f, "receptance", "accelerance"), -(w**2) * H, rtol=1e-15
    )
    Hr = bio.convert_kind(H, f, "mobility", "receptance")
    back = bio.convert_kind(Hr, f, "receptance", "mobility")
    np.testing.assert_allclose(back, H, rtol=1e-15)


@pytest.mark.parametrize(
    ("label", "factor", "kind"),
    [
        ("g/N", G, "accelerance"),
        ("m/s^2/N", 1.0, "accelerance"),
        ("(m/s2)/N", 1.0, "accelerance"),
        ("m/s²/N", 1.0, "accelerance"),
        ("m/s/N", 1.0, "mobility"),
        ("mm/N", 1e-3, "receptance"),
        ("m/kN", 1e-3, "receptance"),
    ],
)
def test_frf_unit(label, factor, kind):
    assert bio.frf_unit(label) == (pytest.approx(factor, rel=1e-15), kind)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(unit="V"), "FRF unit must be"),
        (dict(unit="g/N", quantity="VelocityOverForce"), "disagrees with 'Y axis unit'"),
        (dict(span=0.5), "no frequency line"),
    ],
)
def test_bad_exports_rejected(tmp_path, kw, match):
    p = write(tmp_path / "bad.txt", make_export(F_ALL[:5], np.ones(5), **kw))
    with pytest.raises(ValueError, match=match):
        bio.read_testlab(p)


def test_bad_arguments_rejected(export, tmp_path):
    with pytest.raises(ValueError, match="directions must be one of"):
        bio.read_testlab(export, directions="local")
    with pytest.raises(ValueError, match="kind must be one of"):
        bio.read_testlab(export, kind="compliance")
    with pytest.raises(ValueError, match="cannot read"):
        bio.read_testlab(tmp_path / "missing.txt")
    p = write(tmp_path / "dec.txt", make_export(F_ALL[5:1:-1], np.ones(4)))
    with pytest.raises(ValueError, match="frequency column: freqs must be strictly increasing"):
        bio.read_testlab(p)
    p = write(tmp_path / "mag.txt", make_export(F_ALL[:5], np.ones(5), extra=[("Value type", "Real")]))
    with pytest.raises(ValueError, match="'Value type' must be Complex"):
        bio.read_testlab(p)
    broken = make_export(F_ALL[:5], np.ones(5)) + "1.0e+01\tnot-a-number\t0.0\n"
    with pytest.raises(ValueError, match="must be 'f<TAB>re<TAB>im' numbers"):
        bio.read_testlab(write(tmp_path / "broken.txt", broken))
    head_only = write(tmp_path / "h.txt", make_export(F_ALL[:0], np.ones(0)))
    with pytest.raises(ValueError, match="no data lines"):
        bio.read_testlab(head_only)


def test_read_dispatches_files_and_directories(tmp_path):
    for j in (2, 10, 9):
        write(
            tmp_path / f"FRF 3-{j}.txt", make_export(F_ALL, accelerance(2, 0, F_ALL) / G, ref=(j, "-Z"))
        )
    (tmp_path / "README.md").write_text("not data")
    recs = bio.read(tmp_path)
    assert [r.reference.node for r in recs] == [2, 9, 10]  # natural order, README ignored
    one = bio.read(tmp_path / "FRF 3-9.txt", kind="receptance")
    assert len(one) == 1 and one[0].kind == "receptance"
    (tmp_path / "x.bin").write_bytes(b"\x00\x01garbage")
    with pytest.raises(ValueError, match="cannot tell the format"):
        bio.read(tmp_path / "x.bin")
    with pytest.raises(ValueError, match="no such file"):
        bio.read(tmp_path / "nothing.txt")
