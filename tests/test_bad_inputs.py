"""A table of bad inputs across the API, the readers and the command line.

Every case must be refused: a ``ValueError`` or ``TypeError`` whose message names the
argument (or file) it is about. No other exception type may escape (``LinAlgError``,
``OverflowError``, ``KeyError``, ``IndexError``, ``JSONDecodeError``, ``BadZipFile``,
``FileExistsError``), nothing bad is accepted silently, and the command line answers
with a non-zero status and one line naming the problem, never a traceback.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import cli
from bayesdsm import io as bio

SYS = bd.seed_4dof()
F = np.linspace(5.0, 60.0, 40)
H = SYS.frf(F)
H1 = H[:, :1, :1].copy()


def _offdiag_zero():
    """A diagonal FRF matrix: exact zeros off the diagonal (fine: invertible)."""
    Z = np.zeros_like(H)
    for i in range(4):
        Z[:, i, i] = H[:, i, i]
    return Z


def _singular():
    Z = H.copy()
    Z[:, :, 1] = Z[:, :, 0]
    return Z


def _nan_line():
    Z = H.copy()
    Z[3, 1, 2] = np.nan
    return Z


def _fnan():
    g = F.copy()
    g[5] = np.nan
    return g


# (id, callable, exception types, regex the message must match)
VE, TE, EITHER = (ValueError,), (TypeError,), (ValueError, TypeError)
API = [
    # --- dsm: H
    ("dsm-H-real", lambda: bd.dsm(H.real, F), TE, "H"),
    ("dsm-H-2d", lambda: bd.dsm(H[:, 0], F), VE, "H"),
    ("dsm-H-4d", lambda: bd.dsm(H[None], F), VE, "H"),
    ("dsm-H-empty", lambda: bd.dsm(H[:0], F[:0]), VE, "H"),
    ("dsm-H-nonsquare", lambda: bd.dsm(H[:, :2, :3], F), VE, "H.*square"),
    ("dsm-H-nan", lambda: bd.dsm(_nan_line(), F), VE, "H.*finite"),
    ("dsm-H-inf", lambda: bd.dsm(H * np.inf, F), VE, "H"),
    ("dsm-H-str", lambda: bd.dsm("H", F), TE, "H"),
    ("dsm-H-object", lambda: bd.dsm(np.array([object()]), F), TE, "H"),
    ("dsm-H-list-ragged", lambda: bd.dsm([[1j], [1j, 2j]], F), TE, "H"),
    ("dsm-H-singular", lambda: bd.dsm(_singular(), F), VE, "H.*singular"),
    ("dsm-H-zero", lambda: bd.dsm(np.zeros_like(H), F), VE, "H"),
    ("dsm-H-1e-305", lambda: bd.dsm(H * 1e-305, F), VE, "H"),
    ("dsm-H-1e306", lambda: bd.dsm(H * 1e306, F), VE, "H"),
    (
        "dsm-H-mixed-scales",
        lambda: bd.dsm(H * np.geomspace(1e-300, 1e300, 40)[:, None, None], F),
        VE,
        "H",
    ),
    (
        "dsm-H-offdiag-zero-accel-1e300",
        lambda: bd.dsm(_offdiag_zero(), F * 1e300, kind="accelerance"),
        VE,
        "freqs",
    ),
    # --- dsm: freqs
    ("dsm-f-short", lambda: bd.dsm(H, F[:-1]), VE, "freqs"),
    ("dsm-f-2d", lambda: bd.dsm(H, F[:, None]), VE, "freqs"),
    ("dsm-f-zero", lambda: bd.dsm(H, F - F[0]), VE, "freqs"),
    ("dsm-f-negative", lambda: bd.dsm(H, -F[::-1]), VE, "freqs"),
    ("dsm-f-decreasing", lambda: bd.dsm(H, F[::-1]), VE, "freqs"),
    ("dsm-f-repeated", lambda: bd.dsm(H, np.r_[F[:1], F[:-1]]), VE, "freqs"),
    ("dsm-f-nan", lambda: bd.dsm(H, _fnan()), VE, "freqs"),
    ("dsm-f-inf", lambda: bd.dsm(H, np.r_[F[:-1], np.inf]), VE, "freqs"),
    ("dsm-f-complex", lambda: bd.dsm(H, F + 0j), TE, "freqs"),
    ("dsm-f-str", lambda: bd.dsm(H, "freqs"), TE, "freqs"),
    ("dsm-f-none", lambda: bd.dsm(H, None), EITHER, "freqs"),
    ("dsm-f-1e300", lambda: bd.dsm(H, F * 1e300), VE, "freqs"),
    ("dsm-f-1e-300", lambda: bd.dsm(H, F * 1e-300), VE, "freqs"),
    # --- dsm: options
    ("dsm-kind-bad", lambda: bd.dsm(H, F, kind="displacement"), VE, "kind"),
    ("dsm-kind-none", lambda: bd.dsm(H, F, kind=None), VE, "kind"),
    ("dsm-damping-bad", lambda: bd.dsm(H, F, damping="coulomb"), VE, "damping"),
    ("dsm-order-missing", lambda: bd.dsm(H, F, damping="poly"), VE, "order"),
    ("dsm-order-negative", lambda: bd.dsm(H, F, damping="poly", order=-1), VE, "order"),
    ("dsm-order-float", lambda: bd.dsm(H, F, damping="poly", order=1.5), VE, "order"),
    ("dsm-order-unused", lambda: bd.dsm(H, F, order=2), VE, "order"),
    ("dsm-too-few-lines", lambda: bd.dsm(H[:2], F[:2]), VE, "freqs"),
    ("dsm-poly-too-few", lambda: bd.dsm(H[:6], F[:6], damping="poly", order=6), VE, "freqs"),
    # --- diagnose
    ("diagnose-noise-str", lambda: bd.diagnose(H, F, noise="0.01"), TE, "noise"),
    ("diagnose-noise-zero", lambda: bd.diagnose(H, F, noise=0.0), VE, "noise"),
    ("diagnose-noise-negative", lambda: bd.diagnose(H, F, noise=-0.1), VE, "noise"),
    ("diagnose-noise-nan", lambda: bd.diagnose(H, F, noise=np.nan), VE, "noise"),
    ("diagnose-noise-bool", lambda: bd.diagnose(H, F, noise=True), TE, "noise"),
    ("diagnose-noise-complex", lambda: bd.diagnose(H, F, noise=0.01j), TE, "noise"),
    ("diagnose-noise-shape", lambda: bd.diagnose(H, F, noise=np.ones(3)), VE, "noise"),
    ("diagnose-noise-array-zero", lambda: bd.diagnose(H, F, noise=np.zeros(H.shape)), VE, "noise"),
    ("diagnose-noise-list-str", lambda: bd.diagnose(H, F, noise=["a"]), TE, "noise"),
    ("diagnose-H-zero", lambda: bd.diagnose(np.zeros_like(H), F), VE, "H"),
    ("diagnose-H-nonsquare", lambda: bd.diagnose(H[:, :2, :3], F), VE, "H.*square"),
    ("diagnose-H-1e-305", lambda: bd.diagnose(H * 1e-305, F), VE, "H"),
    ("diagnose-f-1e300", lambda: bd.diagnose(H, F * 1e300), VE, "freqs"),
    ("diagnose-kind-bad", lambda: bd.diagnose(H, F, kind="velocity"), VE, "kind"),
    # --- identify / criticize (input checks come before any sampling)
    ("identify-noise-str", lambda: bd.identify(H, F, noise="0.01"), TE, "noise"),
    ("identify-model-bad", lambda: bd.identify(H, F, model="coulomb"), VE, "model"),
    ("identify-likelihood-bad", lambda: bd.identify(H, F, likelihood="x"), VE, "likelihood"),
    ("identify-seed-negative", lambda: bd.identify(H, F, seed=-1), VE, "seed"),
    ("identify-seed-str", lambda: bd.identify(H, F, seed="1"), TE, "seed"),
    ("identify-H-nonsquare", lambda: bd.identify(H[:, :2, :3], F), VE, "H.*square"),
    ("identify-f-short", lambda: bd.identify(H, F[:-1]), VE, "freqs"),
    ("criticize-noise-str", lambda: bd.criticize(H, F, noise="0.01"), TE, "noise"),
    ("criticize-effects-bad", lambda: bd.criticize(H, F, noise=0.01, effects=["x"]), VE, "effect"),
    ("criticize-H-real", lambda: bd.criticize(H.real, F), TE, "H"),
    ("criticize-kind-bad", lambda: bd.criticize(H, F, kind="x"), VE, "kind"),
    # --- advise_dofs
    ("advise-sizes-bad", lambda: bd.advise_dofs(H, F, noise=0.01, sizes=[9]), VE, "sizes"),
    ("advise-sizes-str", lambda: bd.advise_dofs(H, F, noise=0.01, sizes="2"), EITHER, "sizes"),
    ("advise-band-reversed", lambda: bd.advise_dofs(H, F, noise=0.01, band=(50, 10)), VE, "band"),
    ("advise-top-zero", lambda: bd.advise_dofs(H, F, noise=0.01, top=0), VE, "top"),
    ("advise-noise-str", lambda: bd.advise_dofs(H, F, noise="0.01"), TE, "noise"),
    # --- monte_carlo
    ("mc-level-negative", lambda: bd.monte_carlo(H, F, level=-0.1, n_real=4), VE, "level"),
    ("mc-level-str", lambda: bd.monte_carlo(H, F, level="0.1", n_real=4), TE, "level"),
    ("mc-nreal-zero", lambda: bd.monte_carlo(H, F, level=0.01, n_real=0), VE, "n_real"),
    ("mc-reading-bad", lambda: bd.monte_carlo(H, F, level=0.01, reading="x", n_real=4), VE, "reading"),
    ("mc-f-1e300", lambda: bd.monte_carlo(H, F * 1e300, level=0.01, n_real=4), VE, "freqs"),
    # --- estimate_frf
    ("est-fs-zero", lambda: bd.estimate_frf(np.ones((2, 256, 1)), np.ones((2, 256, 1)), 0.0), VE, "fs"),
    ("est-fs-str", lambda: bd.estimate_frf(np.ones((2, 256, 1)), np.ones((2, 256, 1)), "1"), TE, "fs"),
    (
        "est-method-bad",
        lambda: bd.estimate_frf(np.ones((2, 256, 1)), np.ones((2, 256, 1)), 1.0, method="H9"),
        VE,
        "method",
    ),
    (
        "est-overlap-bad",
        lambda: bd.estimate_frf(np.ones((2, 256, 1)), np.ones((2, 256, 1)), 1.0, overlap=1.0),
        VE,
        "overlap",
    ),
    (
        "est-forces-nan",
        lambda: bd.estimate_frf(np.full((2, 256, 1), np.nan), np.ones((2, 256, 1)), 1.0),
        VE,
        "forces",
    ),
    (
        "est-length-mismatch",
        lambda: bd.estimate_frf(np.ones((2, 256, 1)), np.ones((2, 200, 1)), 1.0),
        VE,
        "responses",
    ),
    # --- System, seed_4dof, modal_damping
    ("System-M-indefinite", lambda: bd.System(np.diag([1.0, -1.0]), np.eye(2)), VE, "M"),
    ("System-M-singular", lambda: bd.System(np.diag([1.0, 0.0]), np.eye(2)), VE, "M"),
    ("System-K-shape", lambda: bd.System(np.eye(2), np.eye(3)), VE, "K"),
    ("System-M-nan", lambda: bd.System(np.full((2, 2), np.nan), np.eye(2)), VE, "M"),
    ("System-M-str", lambda: bd.System("M", np.eye(2)), TE, "M"),
    ("seed_4dof-zeta-negative", lambda: bd.seed_4dof(zeta=-0.02), VE, "zeta"),
    ("modal_damping-zeta-negative", lambda: bd.modal_damping(np.eye(2), np.eye(2), -0.1), VE, "zeta"),
    # --- load
    ("load-missing", lambda: bd.load("/nonexistent/x.nc"), VE, "x.nc|path"),
    ("load-int", lambda: bd.load(3), TE, "path"),
    # --- io.read / io.assemble
    ("read-missing", lambda: bio.read("/nonexistent/file.txt"), VE, "file.txt"),
    ("read-int", lambda: bio.read(3), TE, "path"),
    ("read-kind-bad", lambda: bio.read("/nonexistent/file.txt", kind="x"), VE, "kind"),
    ("read-directions-bad", lambda: bio.read("/nonexistent/file.txt", directions="x"), VE, "directions"),
    ("assemble-empty", lambda: bio.assemble([], [1], [1]), TE, "records"),
    ("assemble-records-int", lambda: bio.assemble(3, [1], [1]), TE, "records"),
]


@pytest.mark.parametrize("case", API, ids=[c[0] for c in API])
def test_api_refuses(case):
    _, call, types, pattern = case
    with pytest.raises(Exception) as info:
        call()
    assert isinstance(info.value, types), f"{type(info.value).__name__}: {info.value}"
    assert re.search(pattern, str(info.value)), str(info.value)


def test_table_is_large():
    assert len(API) + len(READERS) + len(CLI) >= 80
    assert len({c[0] for c in API + READERS + CLI}) == len(API) + len(READERS) + len(CLI)


# ----------------------------------------------------------------------------- readers


def _uff_text(n_header: int, n_points: int, x0: str = "1.00000e+00", dx: str = "1.00000e+00"):
    """An ASCII UFF 58 record (real-imag, even spacing) with a chosen header point count."""
    from test_io_uff_netcdf import random_records

    rng = np.random.default_rng(1)
    rec = random_records(rng, n_freq=8)[0]
    return rec, n_header, n_points, x0, dx


def _write_uff(tmp_path, edit):
    """Write a valid ASCII UFF with 8 points, then apply ``edit`` to its text lines."""
    f = np.arange(1.0, 9.0)
    rec = bio.FRFRecord(f, (1 + 1j) * f, "accelerance", (1, "+Z"), (2, "+Z"), source="x")
    p = tmp_path / "x.unv"
    bio.write_uff([rec], p, binary=False)
    lines = p.read_text().splitlines()
    p.write_text("\n".join(edit(lines)) + "\n")
    return p


def _uff_header_line(lines):
    """Index of record 7 of dataset 58 (ordinate type, point count, spacing, x0, dx, z)."""
    start = lines.index("    58") if "    58" in lines else 1
    return start + 7


def _uff_points(lines, n):
    k = _uff_header_line(lines)
    parts = lines[k].split()
    lines[k] = f"{int(parts[0]):10d}{n:10d}" + lines[k][20:]
    return lines


def _uff_x0(lines, text):
    """Put ``text`` as the first abscissa value (the first data line after record 11)."""
    k = _uff_header_line(lines) + 5
    lines[k] = f"{text:>13}" + lines[k][13:]
    return lines


def _uff_truncate(lines):
    return lines[: len(lines) - 3] + ["    -1"]


def _nc(tmp_path, edit):
    """A bayesdsm netCDF whose dataset is edited with ``edit(ds)`` before writing."""
    import xarray as xr

    f = np.linspace(1.0, 10.0, 6)
    data = bio.FRFData(
        SYS.frf(f)[:, :2, :2],
        f,
        "receptance",
        ["1:+Z", "2:+Z"],
        ["1:+Z", "2:+Z"],
        np.zeros((2, 2), bool),
        {},
    )
    p = tmp_path / "good.nc"
    bio.write_netcdf(data, p)
    ds = xr.load_dataset(p, engine="h5netcdf")
    ds = edit(ds)
    q = tmp_path / "bad.nc"
    ds.to_netcdf(q, engine="h5netcdf")
    return q


def _drop_var(name):
    return lambda ds: ds.drop_vars(name)


def _set_attr(name, value):
    def edit(ds):
        ds.attrs[name] = value
        return ds

    return edit


def _testlab(tmp_path, **kw):
    from test_io_testlab import F_ALL, G, accelerance, make_export, write

    text = make_export(F_ALL, accelerance(0, 0, F_ALL) / G, **kw)
    return write(tmp_path / "FRF 1-1.txt", text)


def _testlab_edit(tmp_path, edit):
    p = _testlab(tmp_path, resp=(1, "+Z"), ref=(1, "+Z"))
    lines = p.read_bytes().decode("latin-1").split("\n")
    p.write_bytes("\n".join(edit(lines)).encode("latin-1"))
    return p


def _replace_header(key, value):
    def edit(lines):
        return [f"{key}\t{value}\t\t\t" if ln.startswith(key + "\t") else ln for ln in lines]

    return edit


def _nan_in_data(column):
    def edit(lines):
        k = next(i for i, ln in enumerate(lines) if ln.strip().startswith("5.0000"))
        parts = lines[k].split("\t")
        parts[column] = "nan"
        lines[k] = "\t".join(parts)
        return lines

    return edit


READERS = [
    ("uff-fewer-points", lambda p: _write_uff(p, lambda ls: _uff_points(ls, 6)), "points|x.unv"),
    ("uff-more-points", lambda p: _write_uff(p, lambda ls: _uff_points(ls, 12)), "points|x.unv"),
    ("uff-x0-1e999", lambda p: _write_uff(p, lambda ls: _uff_x0(ls, "1.00000e+999")), "x.unv"),
    ("uff-truncated", lambda p: _write_uff(p, _uff_truncate), "x.unv"),
    ("uff-garbage", lambda p: _text(p / "g.uff", "    -1\n    58\nnot a number\n    -1\n"), "g.uff"),
    ("uff-empty", lambda p: _text(p / "e.uff", ""), "e.uff"),
    ("nc-missing-H", lambda p: _nc(p, _drop_var("H_real")), "bad.nc"),
    ("nc-missing-freqs", lambda p: _nc(p, _drop_var("freq")), "bad.nc"),
    ("nc-garbled-metadata", lambda p: _nc(p, _set_attr("metadata", "{not json")), "bad.nc"),
    ("nc-garbled-kind", lambda p: _nc(p, _set_attr("kind", "velocity")), "bad.nc"),
    ("nc-missing-rows", lambda p: _nc(p, _drop_var("row_node")), "bad.nc"),
    ("nc-not-netcdf", lambda p: _text(p / "z.nc", "hello"), "z.nc"),
    ("testlab-span-1e999", lambda p: _testlab_edit(p, _replace_header("Span", "1e999 Hz")), "FRF 1-1"),
    (
        "testlab-lines-1e999",
        lambda p: _testlab_edit(p, _replace_header("Number of lines", "1e999")),
        "FRF 1-1",
    ),
    ("testlab-nan-line", lambda p: _testlab_edit(p, _nan_in_data(1)), "FRF 1-1.*line"),
    ("testlab-nan-frequency", lambda p: _testlab_edit(p, _nan_in_data(0)), "FRF 1-1.*line"),
    ("testlab-inf-imag", lambda p: _testlab_edit(p, lambda ls: _nan_in_data(2)(ls)), "FRF 1-1"),
    ("testlab-unit-bad", lambda p: _testlab(p, unit="furlong/N"), "FRF 1-1"),
    ("testlab-truncated", lambda p: _testlab_edit(p, lambda ls: ls[:30]), "FRF 1-1"),
    ("testlab-short-row", lambda p: _testlab_edit(p, lambda ls: ls[:-40] + ["5.0\t1.0"]), "FRF 1-1"),
    ("npz-garbage", lambda p: _text(p / "g.npz", "garbage"), "g.npz"),
]


def _text(path, text):
    path.write_text(text)
    return path


def _read_any(path):
    if path.suffix == ".npz":
        return bio.read_npz(path)
    return bio.read(path)


@pytest.mark.parametrize("case", READERS, ids=[c[0] for c in READERS])
def test_reader_refuses(case, tmp_path):
    _, make, pattern = case
    path = make(tmp_path)
    with pytest.raises(Exception) as info:
        _read_any(path)
    assert isinstance(info.value, (ValueError, TypeError)), f"{type(info.value).__name__}: {info.value}"
    assert re.search(pattern, str(info.value)), str(info.value)


# ----------------------------------------------------------------------------- CLI


def _npz(tmp_path, name="d.npz", **arrays):
    p = tmp_path / name
    np.savez(p, **arrays)
    return str(p)


CLI = [
    ("cli-diagnose-missing", lambda p: ["diagnose", str(p / "none.npz")]),
    ("cli-diagnose-suffix", lambda p: ["diagnose", _text(p / "x.csv", "1,2").as_posix()]),
    ("cli-diagnose-badzip", lambda p: ["diagnose", _text(p / "x.npz", "not a zip").as_posix()]),
    ("cli-diagnose-no-H", lambda p: ["diagnose", _npz(p, freqs=F)]),
    ("cli-diagnose-real-H", lambda p: ["diagnose", _npz(p, H=H.real, freqs=F)]),
    ("cli-diagnose-garbled-nc", lambda p: ["diagnose", _text(p / "x.nc", "garbage").as_posix()]),
    ("cli-diagnose-noise-bad", lambda p: ["diagnose", _npz(p, H=H, freqs=F), "--noise", "abc"]),
    (
        "cli-diagnose-out-is-file",
        lambda p: ["diagnose", _npz(p, H=H, freqs=F), "--out", _text(p / "f", "").as_posix()],
    ),
    ("cli-advise-nonsquare", lambda p: ["advise", _npz(p, H=H[:, :2, :3], freqs=F)]),
    ("cli-criticize-f-1e300", lambda p: ["criticize", _npz(p, H=H, freqs=F * 1e300)]),
    (
        "cli-identify-missing",
        lambda p: ["identify", str(p / "none.txt"), "--points", "1", "--out", str(p / "o"), "--quiet"],
    ),
    (
        "cli-identify-points-bad",
        lambda p: ["identify", "x.txt", "--points", "1:Q", "--out", str(p / "o"), "--quiet"],
    ),
    (
        "cli-identify-band-bad",
        lambda p: ["identify", "x.txt", "--points", "1", "--band", "a", "b", "--out", "o"],
    ),
    (
        "cli-identify-kind-bad",
        lambda p: ["identify", "x.txt", "--points", "1", "--kind", "x", "--out", "o"],
    ),
    (
        "cli-identify-tau-bad",
        lambda p: ["identify", "x.txt", "--points", "1", "--window-tau", "-1", "--out", "o"],
    ),
    ("cli-demo-noise-bad", lambda p: ["demo", "--out", str(p / "o"), "--noise", "nan"]),
    (
        "cli-identify-garbage-file",
        lambda p: [
            "identify",
            _text(p / "g.txt", "garbage").as_posix(),
            "--points",
            "1",
            "--out",
            str(p / "o"),
            "--quiet",
        ],
    ),
    (
        "cli-identify-out-is-file",
        lambda p: [
            "identify",
            _text(p / "g.txt", "x").as_posix(),
            "--points",
            "1",
            "--out",
            _text(p / "f", "").as_posix(),
            "--quiet",
        ],
    ),
    ("cli-criticize-missing", lambda p: ["criticize", str(p / "none.npz")]),
]


@pytest.mark.parametrize("case", CLI, ids=[c[0] for c in CLI])
def test_cli_refuses_in_one_line(case, tmp_path, capsys):
    argv = case[1](tmp_path)
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse: usage + one error line
        code = exc.code
    cap = capsys.readouterr()
    assert code not in (0, None)
    assert "Traceback" not in cap.err + cap.out
    lines = [ln for ln in cap.err.splitlines() if "error:" in ln]
    assert len(lines) == 1, cap.err
