"""``bayesdsm identify`` with several file groups and point sets: a campaign.

Inputs: synthetic Testlab exports of a 3-dof chain (every element measured, 0.1 %
complex noise): group ``beamA`` holds points 1-3, group ``beamB`` points 1-2 only, so
the job ``beamB`` × (1 2 3) must fail while the others complete. The posterior runs
with a cheap sampler (a few seconds per job; its convergence is not the point), patched
into the chain, so the tests that run it use this process or forked ones. The plots
(seconds per job) are replaced by empty files of their names: the chain that draws them
is the one of a single run, tested with its plots in ``test_cli_identify``.
"""

import functools
import json
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

import numpy as np
import pytest
from test_io_testlab import F_ALL, G, make_export, write

import bayesdsm as bd
from bayesdsm import cli
from bayesdsm import io as bio
from bayesdsm.pipeline import campaign, identify_run

pytest.importorskip("matplotlib")
pytest.importorskip("tqdm")

CHEAP = {"n_ensembles": 2, "max_steps": 50, "max_draws": 10, "min_ess": 1}  # ~1 s a job
BAND = ["--band", "5", "60"]
PLOTS = ["identify_frf.png", "identify_L.png", "identify_damping.png"]
JOB_FILES = ("identify.md", "identify.json", "frf.nc", *PLOTS)


@pytest.fixture(scope="module")
def groups(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    M, K = bd.chain([1.0, 1.0, 1.0], [1e5, 1e5, 1e5])
    system = bd.System(M, K, bd.modal_damping(M, K, 0.02))
    f = F_ALL[1:]
    H = system.frf(f)
    e = np.random.default_rng(0).standard_normal((2, *H.shape))
    H = H + 1e-3 * np.abs(H) / np.sqrt(2) * (e[0] + 1j * e[1])
    A = np.concatenate([np.zeros((1, 3, 3)), -((2 * np.pi * f) ** 2)[:, None, None] * H / G])
    folders = {}
    for name, pts in (("beamA", (1, 2, 3)), ("beamB", (1, 2))):
        folders[name] = folder = root / name
        folder.mkdir()
        for i in pts:
            for j in pts:
                text = make_export(F_ALL, A[:, i - 1, j - 1], resp=(i, "+Z"), ref=(j, "+Z"))
                write(folder / f"FRF {i}-{j}.txt", text)
    return folders


@pytest.fixture
def cheap_identify(monkeypatch):
    monkeypatch.setattr(identify_run, "identify", functools.partial(bd.identify, **CHEAP))


@pytest.fixture
def no_plots(monkeypatch):
    def names_only(out, *args):
        for name in PLOTS:
            (out / name).write_bytes(b"")
        return PLOTS

    monkeypatch.setattr(identify_run, "plots", names_only)


def _run(argv, capsys):
    code = cli.main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_campaign_writes_a_folder_per_job_and_a_summary_listing_the_failures(
    groups, tmp_path, capsys, monkeypatch, no_plots
):
    # diagnose refuses the 3 x 3 matrices: a failed step; beamB has no point 3: that job
    # cannot be assembled
    def diagnose_or_refuse(H, *args, **kwargs):
        if H.shape[-1] == 3:
            raise ValueError("the data may indicate a mixed-up channel")
        return bd.diagnose(H, *args, **kwargs)

    monkeypatch.setattr(identify_run, "diagnose", diagnose_or_refuse)
    out = tmp_path / "camp"
    argv = ["identify", "--group", str(groups["beamA"]), "--group", str(groups["beamB"])]
    argv += ["--points", "1", "2", "--points", "1", "2", "3", *BAND, "--out", str(out)]
    code, text, err = _run([*argv, "--skip", "identify", "criticize", "--quiet"], capsys)
    assert code == 1, err
    labels = ["beamA__1-2", "beamA__1-2-3", "beamB__1-2", "beamB__1-2-3"]
    s = json.loads((out / "summary.json").read_text())
    assert [r["label"] for r in s["jobs"]] == labels
    assert [r["status"] for r in s["jobs"]] == ["ok", "failed step", "ok", "ValueError"]
    assert [r["lines"] for r in s["jobs"]] == [56, 56, 56, None]
    assert [f["label"] for f in s["failures"]] == labels[1::2]
    assert s["jobs"][1]["failed_steps"] == {
        "diagnose": "ValueError: the data may indicate a mixed-up channel"
    }
    assert "mixed-up channel" in s["failures"][0]["message"]
    assert "point 3" in s["failures"][1]["message"] and "Traceback" in s["failures"][1]["traceback"]
    assert all(r["rhat_max"] is None and r["converged"] is None for r in s["jobs"])  # no posterior
    md = (out / "summary.md").read_text()
    assert "## Failures" in md and "`beamB__1-2-3`: ValueError" in md
    for label, (group, points) in zip(
        labels[:3], [("beamA", [1, 2]), ("beamA", [1, 2, 3]), ("beamB", [1, 2])], strict=True
    ):
        for name in JOB_FILES:
            assert (out / label / name).is_file(), (label, name)
        # each job is the chain on its own group and points: its DSM is the package's,
        # called directly on that matrix, bit for bit (JSON floats round-trip exactly)
        d = bio.assemble(bio.read(groups[group]), rows=points, cols=points, band=(5.0, 60.0))
        job = json.loads((out / label / "identify.json").read_text())
        np.testing.assert_array_equal(np.array(job["dsm"]["C"]), bd.dsm(d.H, d.freqs, kind=d.kind).C)
        assert job["points"] == [str(p) for p in points]
        assert s["jobs"][labels.index(label)]["seconds"] > 0
    assert not (out / labels[3] / "identify.json").exists()
    assert "beamB__1-2-3: ValueError" in text and "2 failed" in text


@pytest.mark.filterwarnings("ignore:This process .* is multi-threaded:DeprecationWarning")
def test_campaign_bits_do_not_depend_on_the_executor(
    groups, tmp_path, capsys, monkeypatch, cheap_identify
):
    # --workers 2 on two forked worker processes (they inherit the cheap sampler; a Dask
    # LocalCluster would take ~20 s to start here) against the serial run
    pytest.importorskip("distributed")

    @contextmanager
    def two_processes(n):
        assert n == 2
        with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("fork")) as pool:
            yield pool

    monkeypatch.setattr(campaign, "local_cluster", two_processes)
    argv = ["identify", str(groups["beamA"]), "--points", "1", "2", "--points", "2", "3", *BAND]
    argv += ["--skip", "diagnose", "criticize", "--seed", "7", "--quiet"]
    runs = {}
    for name, extra in (("serial", []), ("workers", ["--workers", "2"])):
        code, _, err = _run([*argv, "--out", str(tmp_path / name), *extra], capsys)
        # points 1-2 on 5-60 Hz hold their limiting frequency (50.3 Hz, point 3 held):
        # that job's result is not credible, so the campaign exits 4 (all is written)
        assert code == 4, err
        runs[name] = json.loads((tmp_path / name / "summary.json").read_text())
        assert runs[name]["jobs"][0]["adequate"] is False
    labels = ["beamA__1-2", "beamA__2-3"]
    assert [r["label"] for r in runs["workers"]["jobs"]] == labels
    # job k: seeded by child k of SeedSequence(7), whatever ran it
    children = np.random.SeedSequence(7).spawn(2)
    seeds = [int(c.generate_state(1, np.uint64)[0]) for c in children]
    assert [r["seed"] for r in runs["serial"]["jobs"]] == seeds
    assert [r["seed"] for r in runs["workers"]["jobs"]] == seeds
    for label in labels:
        a, b = (bd.load(tmp_path / name / label / "identification.nc") for name in runs)
        for var in a.var_names:  # C, K, M and the chosen error model's parameters
            np.testing.assert_array_equal(a.draws(var), b.draws(var))
        ja, jb = (json.loads((tmp_path / n / label / "identify.json").read_text()) for n in runs)
        assert ja["identify"] == jb["identify"]
    # the recorded seed repeats a job alone, bit for bit, with today's single-run layout
    code, _, err = _run(
        [
            "identify",
            str(groups["beamA"]),
            "--points",
            "2",
            "3",
            *BAND,
            "--skip",
            "diagnose",
            "criticize",
        ]
        + ["--seed", str(seeds[1]), "--quiet", "--out", str(tmp_path / "alone")],
        capsys,
    )
    assert code == (4 if runs["serial"]["jobs"][1]["adequate"] is False else 0), err
    # the rows carry the posterior's diagnostics, as its identification.nc has them
    for row in runs["serial"]["jobs"]:
        idn = bd.load(tmp_path / "serial" / row["label"] / "identification.nc")
        got = (row["status"], row["converged"], row["rhat_max"], row["ess_min"])
        assert got == ("ok", idn.converged, idn.rhat_max, idn.ess_min)
    alone = bd.load(tmp_path / "alone" / "identification.nc")
    job = bd.load(tmp_path / "serial" / labels[1] / "identification.nc")
    np.testing.assert_array_equal(alone.draws("C"), job.draws("C"))


def test_one_job_keeps_todays_layout(groups, tmp_path, capsys, no_plots):
    # --group with one --points is one job: the files go to --out itself, as from FILES
    common = ["--points", "1", "2", *BAND, "--skip", "diagnose", "identify", "criticize", "--quiet"]
    code, _, err = _run(
        ["identify", "--group", str(groups["beamA"]), *common, "--out", str(tmp_path / "g")], capsys
    )
    assert code == 0, err
    code, _, err = _run(
        ["identify", str(groups["beamA"]), *common, "--out", str(tmp_path / "f")], capsys
    )
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "g").iterdir()) == sorted(
        p.name for p in (tmp_path / "f").iterdir()
    )
    assert not (tmp_path / "g" / "summary.json").exists()
    g, f = (json.loads((tmp_path / x / "identify.json").read_text()) for x in "gf")
    assert g == f


@pytest.mark.parametrize(
    "extra",
    [
        ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
        ["--workers", "0"],
        ["--workers", "two"],
    ],
)
def test_campaign_bad_executor_arguments(extra, capsys):
    argv = ["identify", "x", "--points", "1", "--points", "2", "--out", "o", *extra]
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    assert "usage: bayesdsm" in capsys.readouterr().err


@pytest.mark.parametrize("files", [[], ["x.txt"]])
def test_files_and_group_exactly_one(files, tmp_path, capsys):
    # neither FILES nor --group, or both: a usage error, nothing written
    group = [] if not files else ["--group", "y.txt"]
    code, _, err = _run(
        ["identify", *files, *group, "--points", "1", "--out", str(tmp_path / "o")], capsys
    )
    assert code == 2 and "exactly one" in err
    assert not (tmp_path / "o").exists()


def test_workers_without_dask_exit_2_with_the_install_hint(groups, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    out = tmp_path / "o"
    argv = ["identify", str(groups["beamA"]), "--points", "1", "--points", "2", "--out", str(out)]
    code, text, err = _run([*argv, "--workers", "2", "--quiet"], capsys)
    assert code == 2
    assert "pip install 'bayesdsm[distributed]'" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and text == ""


def test_labels_are_sanitised_and_unique(tmp_path):
    a, b = tmp_path / "my beam (2)", tmp_path / "x" / "my beam (2)"
    for d in (a, b):
        d.mkdir(parents=True)
    (a / "FRF 1-1.txt").write_text("")
    groups = [[a], [b], [a / "FRF 1-1.txt"]]  # a file: its folder names the group
    assert campaign.labels(groups, [[1, "3:+Z"]]) == [
        "my_beam_2__1-3_+Z",
        "my_beam_2__1-3_+Z__2",
        "my_beam_2__1-3_+Z__3",
    ]


def test_help_documents_the_exit_status(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["identify", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for word in ("--group", "--workers", "--scheduler", "Exit status: 0", "1 if", "2 for a usage error"):
        assert word in text
