"""``bayesdsm identify``: reversed points, --kind, --window-tau, exit codes, no half-written
folders, several flag errors at once, warnings counted, point ids and units in outputs.

Truth: the seed's 4-dof chain exported as Testlab files (``test_cli_identify.exports``).
Reversing point p multiplies row and column p of H by −1, hence of H⁻¹ and of C:
``C' = S C S`` with ``S = diag(±1)``, exactly.
"""

import json

import numpy as np
import pytest
from test_cli_identify import exports  # noqa: F401 - the module-scoped fixture

from bayesdsm import cli
from bayesdsm.pipeline import identify_run

pytest.importorskip("matplotlib")
pytest.importorskip("tqdm")

FAST = ["--reciprocity", "--quiet", "--skip", "diagnose", "identify", "criticize"]


def _run(argv, capsys):
    code = cli.main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _C(out):
    s = json.loads((out / "identify.json").read_text())
    return np.array(s["dsm"]["C"]), s


@pytest.mark.parametrize("spec", ["-2", "2:-Z"])
def test_reversed_point_flips_its_row_and_column(exports, tmp_path, capsys, spec):  # noqa: F811
    base, rev = tmp_path / "base", tmp_path / "rev"
    code, _, err = _run(
        ["identify", str(exports), "--points", "1", "2", "3", "4", "--out", str(base), *FAST], capsys
    )
    assert code == 0, err
    code, _, err = _run(
        ["identify", str(exports), "--points", "1", spec, "3", "4", "--out", str(rev), *FAST], capsys
    )
    assert code == 0, err
    C0, _ = _C(base)
    C1, s = _C(rev)
    S = np.diag([1.0, -1.0, 1.0, 1.0])
    np.testing.assert_array_equal(C1, S @ C0 @ S)
    assert s["dofs"] == ["1:+Z", "2:-Z", "3:+Z", "4:+Z"]
    assert any("2:-Z: direction reversed" in n for n in s["assembly_notes"])


def test_kind_flag_converts_and_units_and_dofs_are_reported(exports, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "o"
    argv = ["identify", str(exports), "--points", "1", "2", "3", "4", "--kind", "receptance"]
    code, _, err = _run([*argv, "--out", str(out), *FAST], capsys)
    assert code == 0, err
    C, s = _C(out)
    assert s["kind"] == "receptance"
    assert s["units"]["C"] == "N s/m" and s["units"]["M"] == "kg"
    assert s["dofs"] == ["1:+Z", "2:+Z", "3:+Z", "4:+Z"]
    md = (out / "identify.md").read_text()
    assert "C (N s/m), rows and columns 1:+Z, 2:+Z, 3:+Z, 4:+Z" in md
    base = tmp_path / "b"
    _run(["identify", str(exports), "--points", "1", "2", "3", "4", "--out", str(base), *FAST], capsys)
    C0, _ = _C(base)
    np.testing.assert_allclose(C, C0, rtol=1e-9, atol=1e-9 * np.abs(C0).max())


def test_failed_run_leaves_no_folder(exports, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "sub" / "never"
    code, _, err = _run(
        ["identify", str(exports), "--points", "1", "9", "--out", str(out), *FAST], capsys
    )
    assert code == 1
    assert len([ln for ln in err.splitlines() if "error:" in ln]) == 1
    assert not out.exists()
    assert list((tmp_path / "sub").iterdir()) == []  # no temporary folder left either


def test_out_that_is_a_file_is_refused(exports, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "file"
    out.write_text("keep me")
    code, _, err = _run(["identify", str(exports), "--points", "1", "--out", str(out), *FAST], capsys)
    assert code == 1 and "is not a folder" in err and "Traceback" not in err
    assert out.read_text() == "keep me"


def test_rerun_into_an_existing_folder_replaces_its_files(exports, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "o"
    out.mkdir()
    (out / "mine.txt").write_text("x")
    code, _, err = _run(
        ["identify", str(exports), "--points", "1", "2", "--out", str(out), *FAST], capsys
    )
    assert code == 0, err
    assert (out / "mine.txt").read_text() == "x" and (out / "identify.json").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["o"]


def test_several_flag_errors_in_one_line(capsys):
    argv = ["identify", "x.txt", "--points", "1", "1:Q", "--out", "o", "--band", "a", "5"]
    argv += ["--seed", "-1", "--window-tau", "0"]
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    (line,) = [ln for ln in err.splitlines() if "error:" in ln]
    for flag in ("--points", "--band", "--seed", "--window-tau"):
        assert f"argument {flag}:" in line, line


def test_help_documents_exit_codes_and_reversal(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["identify", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0" in text and "3 identify: a requested analysis step failed" in text
    assert "-3" in text and "3:-Z" in text
    assert set(cli.EXIT_CODES) == {0, 1, 2, 3, 4}


def test_window_tau_and_kind_are_parsed():
    args = cli.build_parser().parse_args(
        ["identify", "x", "--points", "1", "--out", "o", "--window-tau", "0.25", "--kind", "mobility"]
    )
    o = identify_run._options(args)
    assert o.window_tau == 0.25 and o.kind == "mobility"


def test_warnings_are_counted_once():
    from bayesdsm.pipeline.warnlog import counted

    assert counted(["a", "b", "a", "a", "c"]) == ["a (×3)", "b", "c"]
    # the same message from two steps of the chain: once, naming both
    got = counted([("dsm", "bad"), ("identify", "bad"), ("identify", "x")])
    assert got == ["dsm, identify: bad (×2)", "identify: x"]


def test_forest_plot_labels_elements_by_point_id():
    from matplotlib.figure import Figure

    from bayesdsm.plotting import forest_plot

    m = np.array([[2.0, -1.0], [-1.0, 2.0]])
    ax = forest_plot(
        m,
        m - 0.1,
        m + 0.1,
        other=m,
        normalize=False,
        ax=Figure().subplots(),
        dofs=["3:+Z", "4:-Z"],
        unit="N s/m",
    )
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert sorted(labels) == ["3:+Z / 3:+Z", "3:+Z / 4:-Z", "4:-Z / 4:-Z"]
    assert ax.get_xlabel() == "value (N s/m)"
