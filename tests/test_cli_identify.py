"""``bayesdsm identify`` on small synthetic Testlab exports of a known system.

Truth: the seed's 4-dof chain (``seed_4dof``). Its accelerance ``-ω² H`` is exported in
g/N for the upper triangle H(i, j), i <= j, of points 1-4 (as a roving test would give
one row and one column); one file carries a reversed response direction label with the
numbers as such a transducer would record them. Noise-free, so the deterministic DSM
must return the true C up to the export's 15 significant digits.
"""

import dataclasses
import json

import numpy as np
import pytest
from test_io_testlab import F_ALL, G, make_export, write

import bayesdsm as bd
from bayesdsm import cli
from bayesdsm import io as bio
from bayesdsm.pipeline import identify_run

pytest.importorskip("matplotlib")
pytest.importorskip("tqdm")

SYS = bd.seed_4dof()
FLIPPED = (2, 4)  # H(2,4) exported with response label -Z: the numbers change sign


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    folder = tmp_path_factory.mktemp("testlab")
    f = F_ALL[1:]
    A = -((2 * np.pi * f) ** 2)[:, None, None] * SYS.frf(f) / G  # g/N
    A = np.concatenate([A[:1] * 0, A])  # the 0 Hz line Testlab exports (dropped by the reader)
    for i in range(1, 5):
        for j in range(i, 5):
            flip = (i, j) == FLIPPED
            text = make_export(
                F_ALL,
                (-1 if flip else 1) * A[:, i - 1, j - 1],
                resp=(i, "-Z" if flip else "+Z"),
                ref=(j, "+Z"),
            )
            write(folder / f"FRF {i}-{j}.txt", text)
    return folder


def _run(argv, capsys):
    code = cli.main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_identify_recovers_C_and_writes_everything(exports, tmp_path, capsys):
    out = tmp_path / "run"
    code, text, err = _run(
        [
            "identify",
            str(exports),
            "--points",
            "1",
            "2",
            "3",
            "4",
            "--reciprocity",
            "--out",
            str(out),
            "--skip",
            "identify",
            "criticize",
        ],
        capsys,
    )
    assert code == 0, err
    for name in (
        "identify.md",
        "identify.json",
        "frf.nc",
        "identify_frf.png",
        "identify_L.png",
        "identify_damping.png",
    ):
        assert (out / name).stat().st_size > 0
    s = json.loads((out / "identify.json").read_text())
    C = np.array(s["dsm"]["C"])
    # noise-free: exact recovery up to the export's 15-digit rounding amplified by
    # cond(H) (< 1e4 here); 1e-7 is a wide margin
    assert np.linalg.norm(C - SYS.C) / np.linalg.norm(SYS.C) < 1e-7
    assert s["dsm"]["fraction_lines_L_not_psd"] == 0.0
    # six lower-triangle elements filled from their transposes, and said so
    assert len(s["reciprocity_filled"]) == 6
    assert any("direction signs" in a and "x -1" in a for a in s["applied"])
    # the steps not requested are reported as such, the others ran
    assert s["not_requested"] == ["identify", "criticize"]
    assert s["ran"] == ["read", "assemble", "diagnose", "dsm"]
    # the netCDF holds the assembled matrix, bit for bit
    data = bio.read_netcdf(out / "frf.nc")
    Hs = bio.assemble(bio.read(exports), rows=[1, 2, 3, 4], cols=[1, 2, 3, 4], reciprocity=True).H
    np.testing.assert_array_equal(data.H, Hs)
    md = (out / "identify.md").read_text()
    assert "filled by reciprocity" in md and "Deterministic DSM" in md
    assert "ran" in text and str(out) in text
    assert "bayesdsm identify" in err  # the progress bar


def test_identify_without_reciprocity_names_the_missing_elements(exports, tmp_path, capsys):
    code, _, err = _run(
        ["identify", str(exports), "--points", "1", "2", "--out", str(tmp_path / "x"), "--quiet"], capsys
    )
    assert code == 1
    assert "H(2:+Z,1:+Z)" in err and "reciprocity=True would fill" in err


def test_identify_submatrix_and_band(exports, tmp_path, capsys):
    out = tmp_path / "sub"
    code, _, err = _run(
        [
            "identify",
            *(str(p) for p in sorted(exports.glob("FRF [13]-[13].txt"))),
            "--points",
            "1",
            "3",
            "--reciprocity",
            "--band",
            "5",
            "60",
            "--out",
            str(out),
            "--quiet",
            "--skip",
            "diagnose",
            "identify",
            "criticize",
        ],
        capsys,
    )
    assert code == 0, err
    s = json.loads((out / "identify.json").read_text())
    assert s["n_records"] == 3 and s["dofs"] == ["1:+Z", "3:+Z"]
    assert s["band_hz"] == [5.0, 60.0] and s["lines"] == 56
    # the 2x2 of the true receptance reproduces the same DSM as the package called directly
    f = np.arange(5.0, 61.0)
    H = SYS.frf(f)[:, [0, 2]][:, :, [0, 2]]
    C = bd.dsm(H, f).C
    np.testing.assert_allclose(np.array(s["dsm"]["C"]), C, rtol=1e-7, atol=1e-9 * np.abs(C).max())


@pytest.mark.parametrize(
    "argv",
    [
        ["identify"],
        ["identify", "x.txt", "--out", "o"],
        ["identify", "x.txt", "--points", "1", "--out", "o", "--band", "10"],
        ["identify", "x.txt", "--points", "1", "--out", "o", "--skip", "dsm"],
        ["identify", "x.txt", "--points", "1", "--out", "o", "--damping", "poly"],
    ],
)
def test_identify_bad_arguments(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    assert "usage: bayesdsm" in capsys.readouterr().err


def test_identify_missing_file(tmp_path, capsys):
    code, _, err = _run(
        [
            "identify",
            str(tmp_path / "none.txt"),
            "--points",
            "1",
            "--out",
            str(tmp_path / "o"),
            "--quiet",
        ],
        capsys,
    )
    assert code == 1 and "error" in err


def test_identify_runs_the_posterior(tmp_path, capsys):
    # a 2-dof chain (both modes below 100 Hz), every element measured, 0.1 % complex noise
    M, K = bd.chain([1.0, 1.0], [1e5, 1e5])
    system = bd.System(M, K, bd.modal_damping(M, K, 0.02))
    f = F_ALL[1:]
    H = system.frf(f)
    e = np.random.default_rng(0).standard_normal((2, *H.shape))
    H = H + 1e-3 * np.abs(H) / np.sqrt(2) * (e[0] + 1j * e[1])
    A = np.concatenate([np.zeros((1, 2, 2)), -((2 * np.pi * f) ** 2)[:, None, None] * H / G])
    for i in (1, 2):
        for j in (1, 2):
            write(
                tmp_path / f"FRF {i}-{j}.txt",
                make_export(F_ALL, A[:, i - 1, j - 1], resp=(i, "+Z"), ref=(j, "+Z")),
            )
    out = tmp_path / "post"
    files = [str(p) for p in sorted(tmp_path.glob("*.txt"))]
    code, _, err = _run(
        [
            "identify",
            *files,
            "--points",
            "1",
            "2",
            "--band",
            "1",
            "100",
            "--out",
            str(out),
            "--quiet",
            "--skip",
            "criticize",
        ],
        capsys,
    )
    assert code == 0, err
    s = json.loads((out / "identify.json").read_text())
    assert "identify" in s["ran"]
    mean, lo, hi = (np.array(s["identify"][k]) for k in ("mean", "lo90", "hi90"))
    # the 90 % interval is 3.29 posterior sd wide; the truth within 5 sd of the mean
    sd = (hi - lo) / 3.29
    assert np.all(np.abs(mean - system.C) < 5 * sd)
    idn = bd.load(out / "identification.nc")
    np.testing.assert_allclose(idn.mean("C"), mean, rtol=1e-12)
    assert "Posterior of the damping matrix" in (out / "identify.md").read_text()


def test_identify_reports_a_failing_step_and_carries_on(exports, tmp_path, capsys, monkeypatch):
    def refuse(*args, **kwargs):
        raise ValueError("the data may indicate negative damping")

    monkeypatch.setattr(identify_run, "identify", refuse)
    out = tmp_path / "fail"
    code, text, err = _run(
        [
            "identify",
            str(exports),
            "--points",
            "1",
            "2",
            "3",
            "4",
            "--reciprocity",
            "--out",
            str(out),
            "--quiet",
            "--skip",
            "diagnose",
            "criticize",
        ],
        capsys,
    )
    assert code == 3, err  # the posterior was asked for and does not exist: not a success
    s = json.loads((out / "identify.json").read_text())
    assert s["failed"] == {"identify": "ValueError: the data may indicate negative damping"}
    assert s["exit_code"] == 3
    assert "identify" not in s["ran"] and "dsm" in s["ran"]
    (line,) = [ln for ln in err.splitlines() if "error:" in ln]  # one error line, on stderr
    assert "identify failed" in line and "Traceback" not in err
    assert "No credible result" in text  # the verdict
    assert "Failed: identify" in (out / "identify.md").read_text()


@pytest.mark.slow  # ~1.5 min: identify and then the K-fold comparisons of criticize
def test_identify_runs_the_criticism(exports, tmp_path, capsys):
    # The criticism step runs on the assembled matrix and its report lands in identify.md.
    # (The exports are noise-free up to 15-digit rounding: its leakage grid once grew without
    # bound on such data and exhausted memory. The cause it names on noise-free data is not
    # asserted: any round-off structure is "significant" against a ~1e-15 noise level.)
    out = tmp_path / "crit"
    code, _, err = _run(
        [
            "identify",
            str(exports),
            "--points",
            "1",
            "2",
            "3",
            "4",
            "--reciprocity",
            "--out",
            str(out),
            "--quiet",
            "--skip",
            "identify",
        ],
        capsys,
    )
    assert code == 0, err
    s = json.loads((out / "identify.json").read_text())
    assert "criticize" in s["ran"]
    assert s["criticize"]["cause"] in ("none", *bd.criticism.EFFECTS)
    assert "## Criticism" in (out / "identify.md").read_text()


def test_identify_chain_runs_from_python_as_from_the_command_line(exports, tmp_path, capsys):
    # identify_run.run takes IdentifyOptions (or parsed arguments) and prints nothing
    opts = identify_run.IdentifyOptions(
        files=[exports],
        points=[1, 2, 3, 4],
        out=tmp_path / "py",
        reciprocity=True,
        skip=("diagnose", "identify", "criticize"),
    )
    steps = []
    s = identify_run.run(opts, steps.append)
    assert steps == list(identify_run.STEPS)
    assert s["ran"] == ["read", "assemble", "dsm", "write"]
    assert capsys.readouterr().out == ""
    np.testing.assert_allclose(np.array(s["dsm"]["C"]), SYS.C, rtol=1e-7, atol=1e-9 * SYS.C.max())
    assert json.loads((tmp_path / "py" / "identify.json").read_text())["dsm"] == s["dsm"]
    bad_options = [({"skip": ("dsm",)}, "skip"), ({"damping": "poly"}, "damping"), ({"out": 3}, "out")]
    for bad, arg in bad_options:
        with pytest.raises((ValueError, TypeError), match=arg):
            identify_run.run(dataclasses.replace(opts, **bad))
