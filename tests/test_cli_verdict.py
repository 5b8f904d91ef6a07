"""``bayesdsm identify``'s verdict, default band and exit status 4; warnings counted once.

Truths:
- the 2×2 block of points 1–2 of a 3-dof chain (unit masses, 1e5 N/m springs): with
  point 3 held its reduced dynamic stiffness has a pole at √(k/m)/2π = 50.33 Hz, the
  limiting frequency, so a band holding it is not one where the dof set is valid;
- the real UFSC hammer row (issue 14): the driving point 3-3 fitted as 1 dof on
  1–800 Hz, an 11-mode beam, is not credible (the model misses 94 % of |H|).
"""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_sampler_errors import chain3_exports  # noqa: F401 - the fixture

import bayesdsm as bd
from bayesdsm import cli
from bayesdsm.pipeline import identify_run

pytest.importorskip("matplotlib")
pytest.importorskip("tqdm")

ROOT = Path(__file__).resolve().parents[1]
HAMMER = [
    p / "hammer"
    for p in (ROOT.parent / "shared/data/ufsc-beam", ROOT.parents[1] / "shared/data/ufsc-beam")
    if (p / "hammer").is_dir()
]
F_LIM = np.sqrt(1e5) / (2 * np.pi)  # 50.33 Hz
CHEAP = {"n_ensembles": 2, "max_steps": 300}  # the verdict, not the posterior, is tested


def _run(argv, capsys):
    code = cli.main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _files(folder):
    return [str(p) for p in sorted(folder.glob("*.txt"))]


def test_default_band_is_below_the_limiting_frequency(chain3_exports, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "o"
    argv = ["identify", *_files(chain3_exports), "--points", "1", "2", "--out", str(out)]
    code, text, err = _run([*argv, "--quiet", "--skip", "identify", "criticize"], capsys)
    assert code == 0, err  # the DSM on the valid band: passive, no limiting frequency in it
    s = json.loads((out / "identify.json").read_text())
    b = s["band"]
    assert b["source"] == "limiting frequency"
    assert b["limiting_frequency"] == pytest.approx(F_LIM, abs=1.0)  # 1 Hz lines
    assert b["hz"][1] < b["limiting_frequency"] and s["band_hz"] == b["hz"]
    assert s["lines"] == b["lines"] < s["assembled"]["lines"]
    md = (out / "identify.md").read_text()
    assert md.startswith("# bayesdsm identify\n\n## Verdict: credible")
    assert f"Band fitted: {b['hz'][0]:g}-{b['hz'][1]:g} Hz" in md and "limiting frequency" in md
    assert "(limiting frequency)" in text


def test_explicit_band_is_respected_and_checked(chain3_exports, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "o"
    argv = ["identify", *_files(chain3_exports), "--points", "1", "2", "--band", "5", "60"]
    code, text, err = _run(
        [*argv, "--out", str(out), "--quiet", "--skip", "identify", "criticize"], capsys
    )
    assert code == 4, err  # the band holds the limiting frequency: not credible
    s = json.loads((out / "identify.json").read_text())
    assert s["band"]["source"] == "--band" and s["band_hz"] == [5.0, 60.0]
    assert s["verdict"]["adequate"] is False and s["exit_code"] == 4
    assert any("limiting frequency" in r for r in s["verdict"]["reasons"])
    assert any("--band 5" in t for t in s["verdict"]["todo"])  # what to do: the valid band
    md = (out / "identify.md").read_text()
    assert md.startswith("# bayesdsm identify\n\n## Verdict: NOT credible")
    assert "What to do:" in md
    assert (out / "frf.nc").is_file()  # results are written on exit 4 too
    assert "INADEQUATE" in text.splitlines()[0]


def test_adequacy_exit():
    assert identify_run.adequacy_exit({"adequate": False}) == 4
    assert identify_run.adequacy_exit({"adequate": True}) is None
    assert identify_run.adequacy_exit({"adequate": None}) is None  # no result: exit 3 decides


def test_exit_codes_are_documented(capsys):
    assert "model check failed" in cli.EXIT_CODES[4]
    with pytest.raises(SystemExit):
        cli.main(["identify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "4 identify: the result is not credible" in text
    assert "limiting frequency" in text  # the default band


@pytest.mark.skipif(not HAMMER, reason="UFSC beam data not present")
def test_ufsc_one_dof_on_the_whole_band_is_not_credible(tmp_path, capsys, monkeypatch):
    # the run: a 1-dof model of the 11-mode beam on 1-800 Hz
    monkeypatch.setattr(identify_run, "identify", lambda *a, **k: bd.identify(*a, **k, **CHEAP))
    out = tmp_path / "o"
    argv = ["identify", str(HAMMER[0]), "--points", "3", "--band", "1", "800", "--out", str(out)]
    code, text, err = _run([*argv, "--quiet", "--skip", "criticize"], capsys)
    assert code == 4, err
    s = json.loads((out / "identify.json").read_text())
    assert s["identify"]["adequate"] is False and s["verdict"]["adequate"] is False
    level = s["identify"]["adequacy"]["noise_level"]
    assert level > 0.5  # measured 0.944: the model misses most of |H|
    md = (out / "identify.md").read_text()
    assert md.startswith("# bayesdsm identify\n\n## Verdict: NOT credible")
    assert md.index("## Verdict") < md.index("## Posterior of the damping matrix")
    assert text.splitlines()[0].startswith("bayesdsm identify: Model check: INADEQUATE")
    assert bd.load(out / "identification.nc").adequate is False


@pytest.mark.skipif(not HAMMER, reason="UFSC beam data not present")
def test_ufsc_one_dof_default_band_is_below_its_limiting_frequency(tmp_path, capsys, monkeypatch):
    # By default the band stops below the driving point's limiting frequency (13 Hz);
    # there the hammer row looks non-passive (weighted passivity vote -1.00), so the
    # posterior is refused: no credible result (exit 3), said first in the report.
    monkeypatch.setattr(identify_run, "identify", lambda *a, **k: bd.identify(*a, **k, **CHEAP))
    out = tmp_path / "o"
    argv = ["identify", str(HAMMER[0]), "--points", "3", "--out", str(out)]
    code, _, err = _run([*argv, "--quiet", "--skip", "criticize"], capsys)
    s = json.loads((out / "identify.json").read_text())
    b = s["band"]
    assert b["source"] == "limiting frequency" and b["hz"][1] < b["limiting_frequency"] < 20
    assert code == 3 and s["verdict"]["adequate"] is None, err
    md = (out / "identify.md").read_text()
    assert md.startswith("# bayesdsm identify\n\n## Verdict: no result")
    # the ConventionWarning of dsm and identify: one note naming both steps
    conv = [n for n in s["notes"] if "tr Imag H⁻¹ is negative" in n]
    assert len(conv) == 1 and conv[0].startswith("dsm, identify:")


def _npz(path, H, f):
    np.savez(path, H=H, freqs=f)
    return path


def _thrice(fn):
    def wrapped(*args, **kwargs):
        for _ in range(3):
            warnings.warn("the same warning", bd.BayesDSMWarning, stacklevel=2)
        return fn(*args, **kwargs)

    return wrapped


@pytest.mark.parametrize(
    ("command", "module", "name"),
    [
        ("diagnose", "bayesdsm.diagnostics", "diagnose"),
        ("advise", "bayesdsm.advisor", "advise_dofs"),
        ("criticize", "bayesdsm.criticism", "criticize"),
    ],
)
def test_subcommands_print_each_warning_once_with_its_count(
    command, module, name, tmp_path, capsys, monkeypatch
):
    import importlib

    mod = importlib.import_module(module)
    real = getattr(mod, name)
    if command == "criticize":  # the real criticism takes minutes: refuse after warning
        real = lambda *a, **k: (_ for _ in ()).throw(ValueError("refused"))  # noqa: E731
    monkeypatch.setattr(mod, name, _thrice(real))
    s = bd.seed_4dof()
    f = np.linspace(1.0, 100.0, 120)
    path = _npz(tmp_path / "h.npz", s.frf(f), f)
    code, _, err = _run([command, str(path), "--out", str(tmp_path / "o"), "--noise", "0.01"], capsys)
    lines = [ln for ln in err.splitlines() if "the same warning" in ln]
    assert lines == [f"bayesdsm {command}: warning: the same warning (×3)"], err
    assert code == (2 if command == "criticize" else 0)
