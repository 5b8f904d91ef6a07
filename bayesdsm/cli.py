"""Command-line interface: ``bayesdsm <subcommand> ...``.

The only module that prints. Each subcommand is a pair of functions: ``_<name>_parser``
registers its arguments on the subparsers and ``cmd_<name>(args) -> int`` runs it; add a
subcommand by writing both and listing the parser function in ``SUBCOMMANDS``.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from . import _validate as v
from .dsm import dsm
from .noise import add_noise, noise_std
from .posterior import identify
from .systems import seed_4dof
from .types import DAMPING_MODELS

__all__ = ["main"]

#: Frequency grid of the built-in demo: 240 lines, 0.5–120 Hz (all four modes).
DEMO_FREQS = (0.5, 120.0, 240)


def _positive_float(text: str) -> float:
    try:
        val = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number; received {text!r}") from exc
    if not np.isfinite(val) or val <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0; received {text!r}")
    return val


def _nonnegative_int(text: str) -> int:
    try:
        val = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected an integer; received {text!r}") from exc
    if val < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; received {text!r}")
    return val


def _format_matrix(A: np.ndarray, fmt: str = "{:8.3f}") -> list[str]:
    return ["  ".join(fmt.format(x) for x in row) for row in A]


# --------------------------------------------------------------------------- demo


def _demo_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="identify C of the seed's 4-dof chain from noisy FRFs, with intervals; plot",
        description=(
            "Built-in example: the seed's 4-dof fixed-free chain (k = 1e5 N/m, m = 1 kg, 2 %% "
            "modal damping), 240 lines 0.5-120 Hz, complex Gaussian noise of std r|H| per "
            "line and element. Identifies C by the deterministic DSM regression "
            "(bayesdsm.dsm) and by the posterior of the FRF-domain likelihood "
            "(bayesdsm.identify, noise level unknown), and prints both next to the truth."
        ),
    )
    p.add_argument("--out", required=True, type=Path, help="output directory for plots and JSON")
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="noise seed (default 0)")
    p.add_argument(
        "--noise", type=_positive_float, default=1e-3, help="relative noise r (default 1e-3 = 0.1 %%)"
    )
    p.add_argument("--progress", action="store_true", help="show the sampler's progress bar")
    p.set_defaults(func=cmd_demo)


def demo_data(noise: float, seed: int) -> dict[str, object]:
    """The demo's system, grid, noisy FRF and DSM result (no sampling, printing or files).

    The noise uses the first child of ``SeedSequence(seed)``; :func:`cmd_demo` gives the
    second to the sampler.
    """
    system = seed_4dof()
    f = np.linspace(*DEMO_FREQS)
    H_true = system.frf(f)
    child = np.random.SeedSequence(seed).spawn(2)[0]
    H = add_noise(H_true, noise_std(H_true, noise), seed=np.random.default_rng(child))
    return {"system": system, "freqs": f, "H_true": H_true, "H": H, "result": dsm(H, f)}


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the demo: print C (DSM and posterior) next to the truth, write plots and JSON."""
    from matplotlib.figure import Figure

    from .plotting import forest_plot, matrix_plot, singular_value_plot, spatial_plot

    d = demo_data(args.noise, args.seed)
    system, f, result = d["system"], d["freqs"], d["result"]
    sampler_seed = np.random.default_rng(np.random.SeedSequence(args.seed).spawn(2)[1])
    post = identify(d["H"], f, seed=sampler_seed, progress=args.progress)
    C_true, C_dsm = system.C, result.C
    C_mean = post.mean("C")
    lo, hi = post.interval("C", 0.9)
    rel = lambda C: float(np.linalg.norm(C - C_true) / np.linalg.norm(C_true))  # noqa: E731
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    print(
        f"bayesdsm demo: {system.name}, {f.size} lines {f[0]:g}-{f[-1]:g} Hz, relative "
        f"noise {args.noise:g} (seed {args.seed}); noise level treated as unknown"
    )
    print(f"posterior: {post!r}")
    print(f"{'element':>8} {'true':>9} {'DSM Eq.4':>9} {'posterior mean':>15}  90 % interval")
    for i, j in zip(*np.triu_indices(system.n), strict=True):
        inside = "" if lo[i, j] <= C_true[i, j] <= hi[i, j] else "  (truth outside)"
        print(
            f"{f'C[{i},{j}]':>8} {C_true[i, j]:9.3f} {C_dsm[i, j]:9.3f} {C_mean[i, j]:15.4f}"
            f"  [{lo[i, j]:.4f}, {hi[i, j]:.4f}]{inside}"
        )
    print(
        f"relative Frobenius error of C: DSM regression {rel(C_dsm):.2e}, "
        f"posterior mean {rel(C_mean):.2e}"
    )

    files = {}
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    spatial_plot(
        f,
        d["H"],
        ref=d["H_true"],
        fig=fig,
        labels=("noisy", "truth"),
        title="|H| (m/N): noisy FRF vs truth",
    )
    files["frf"] = _save(fig, out / "demo_frf.png")
    w = 2 * np.pi * f
    L_draws = w[None, :, None, None] * post.draws("C")[:, None]
    band = tuple(np.quantile(L_draws, [0.05, 0.95], axis=0))
    half = (band[1] - band[0]) / 2 / np.maximum(np.abs(system.L(f)), 1e-300)
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    spatial_plot(
        f,
        result.L,
        part="real",
        ref=system.L(f),
        band=band,
        fig=fig,
        labels=("Imag H⁻¹ (noisy)", "ωC true"),
        title="L(ω) (N/m): Imag H⁻¹ of the noisy H, truth, posterior 90 % band of ωC "
        f"(median half-width {np.median(half):.1e} of |ωC|; y clipped to truth)",
    )
    true_L = system.L(f)
    for ax, Lij in zip(fig.axes, true_L.reshape(f.size, -1).T, strict=False):
        pad = 0.25 * (Lij.max() - Lij.min()) + 1e-12
        ax.set_ylim(Lij.min() - pad, Lij.max() + pad)
    files["L"] = _save(fig, out / "demo_L.png")
    fig = Figure(figsize=(6.0, 4.6), layout="constrained")
    ax = forest_plot(C_mean, lo, hi, truth=C_true, other=C_dsm, ax=fig.subplots())
    ax.set_title("C: posterior mean and 90 % interval vs DSM regression", fontsize=9)
    files["forest"] = _save(fig, out / "demo_forest.png")
    fig = Figure(figsize=(6.2, 4.6), layout="constrained")
    ax = matrix_plot(C_mean, ref=C_true, ax=fig.subplots())
    ax.set_title("C posterior mean (true in parentheses), N s/m", fontsize=9)
    files["C"] = _save(fig, out / "demo_C.png")
    fig = Figure(figsize=(6.2, 4.0), layout="constrained")
    ax = singular_value_plot(f, np.linalg.svd(d["H"], compute_uv=False), ax=fig.subplots())
    ax.set_title("singular values of the noisy H (m/N)", fontsize=9)
    files["sv"] = _save(fig, out / "demo_singular_values.png")
    post.to_netcdf(out / "demo_posterior.nc")

    summary = {
        "system": system.name,
        "freqs_hz": [float(f[0]), float(f[-1]), int(f.size)],
        "noise": {
            "reading": "complex Gaussian, std r|H| per line and element",
            "r": args.noise,
            "seed": args.seed,
            "treated_as": "unknown (noise_scale sampled)",
        },
        "C_true": C_true.tolist(),
        "C_dsm": C_dsm.tolist(),
        "C_posterior_mean": C_mean.tolist(),
        "C_interval_90": [lo.tolist(), hi.tolist()],
        "relative_error_C": {"dsm": rel(C_dsm), "posterior_mean": rel(C_mean)},
        "converged": post.converged,
        "rhat_max": post.rhat_max,
        "ess_min": post.ess_min,
        "files": {k: p.name for k, p in files.items()} | {"posterior": "demo_posterior.nc"},
    }
    (out / "demo.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {', '.join(p.name for p in files.values())}, demo_posterior.nc and demo.json to {out}")
    return 0


def _save(fig: object, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


# --------------------------------------------------------------------------- identify

#: The chain's steps, in order; the analysis steps run only where the package has them.
IDENTIFY_STEPS = ("read", "assemble", "diagnose", "dsm", "identify", "criticize", "write")
#: Steps that run only where the package has them (and that ``--skip`` may drop).
OPTIONAL_STEPS = ("diagnose", "identify", "criticize")


def _point(text: str) -> int | str:
    """A point id (``3``) or a dof (``3:+Z``)."""
    return int(text) if text.isdigit() else text


def _band(text: str) -> float:
    try:
        val = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a frequency in Hz; received {text!r}") from exc
    if not np.isfinite(val) or val < 0:
        raise argparse.ArgumentTypeError(f"expected a finite frequency >= 0; received {text!r}")
    return val


def _identify_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify",
        help="read measured FRF files, assemble the square FRF matrix of --points and identify C",
        description=(
            "Run the chain on measured files: read (Testlab ASCII, UFF 58, bayesdsm netCDF; "
            "units and direction signs applied explicitly), assemble the square matrix of "
            "--points (reciprocity only with --reciprocity), diagnose, identify the damping "
            "(deterministic DSM always; the Bayesian posterior, diagnosis and criticism where "
            "this version of bayesdsm has them), and write a markdown report, plots, JSON and "
            "netCDF to --out."
        ),
    )
    p.add_argument("files", nargs="+", type=Path, help="FRF files or folders")
    p.add_argument(
        "--points",
        nargs="+",
        type=_point,
        required=True,
        help="point ids (or dofs such as 3:+Z) of the square matrix",
    )
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument(
        "--reciprocity",
        action="store_true",
        help="fill unmeasured H(i,j) from H(j,i) (an assumption: off by default)",
    )
    p.add_argument(
        "--band",
        nargs=2,
        type=_band,
        metavar=("F_LO", "F_HI"),
        default=None,
        help="keep only lines in [F_LO, F_HI] Hz",
    )
    p.add_argument(
        "--duplicates",
        choices=("error", "first"),
        default="error",
        help="an element measured twice: stop (default) or use the first file",
    )
    p.add_argument(
        "--damping",
        choices=DAMPING_MODELS[:3],
        default="viscous",
        help="damping model (default viscous)",
    )
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="sampler seed (default 0)")
    p.add_argument(
        "--skip",
        nargs="+",
        choices=OPTIONAL_STEPS,
        default=[],
        help="analysis steps not to run (e.g. the slow identify)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_identify)


def _json_safe(obj: object) -> object:
    return json.loads(json.dumps(obj, default=lambda x: x.tolist() if hasattr(x, "tolist") else str(x)))


def run_identify(args: argparse.Namespace, progress: Callable[[str], None] = lambda step: None) -> dict:
    """The identify chain (no printing): returns a JSON-friendly summary; writes into ``args.out``."""
    import warnings

    from . import io as bio

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {
        "files": [str(f) for f in args.files],
        "points": [str(p) for p in args.points],
        "ran": [],
        "failed": {},
        "not_requested": list(args.skip),
        "notes": [],
    }

    progress("read")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        records = bio.read(args.files)
    summary["notes"] += [str(w.message) for w in caught]
    summary["n_records"] = len(records)
    summary["ran"].append("read")

    progress("assemble")
    band = tuple(args.band) if args.band is not None else None
    data = bio.assemble(
        records,
        rows=args.points,
        cols=args.points,
        reciprocity=args.reciprocity,
        band=band,
        duplicates=args.duplicates,
    )
    H, f, kind = data.H, data.freqs, data.kind
    md = data.metadata
    summary.update(
        kind=kind,
        dofs=[str(d) for d in data.rows],
        lines=int(f.size),
        band_hz=[float(f[0]), float(f[-1])],
        reciprocity_filled=md["reciprocity_filled"],
        differences=md["differences"],
        assembly_notes=md["notes"],
        applied=sorted({a for e in md["elements"] for a in e["applied"]}),
    )
    summary["ran"].append("assemble")
    bio.write_netcdf(data, out / "frf.nc")

    results: dict = {}
    for step in ("diagnose", "dsm", "identify", "criticize"):
        progress(step)
        if step in args.skip:
            continue
        fn = dsm if step == "dsm" else getattr(_package(), step)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                if step == "dsm":
                    results[step] = fn(H, f, kind=kind, damping=args.damping)
                elif step == "diagnose":
                    results[step] = fn(H, f, kind=kind)
                elif step == "identify":
                    results[step] = fn(H, f, kind=kind, model=args.damping, seed=args.seed)
                else:
                    results[step] = fn(H, f, kind=kind, seed=args.seed)
            except ValueError as exc:
                if step == "dsm":
                    raise
                # e.g. identify refusing non-passive data: the data's verdict, reported, not fatal
                summary["failed"][step] = str(exc)
                continue
            finally:
                summary["notes"] += [f"{step}: {w.message}" for w in caught]
        summary["ran"].append(step)

    progress("write")
    r = results["dsm"]
    summary["dsm"] = {
        "damping": r.damping,
        "C": None if r.C is None else r.C.tolist(),
        "D": None if r.D is None else r.D.tolist(),
        "K": r.K.tolist(),
        "M": r.M.tolist(),
    }
    Ls = 0.5 * (r.L + np.swapaxes(r.L, -1, -2))
    summary["dsm"]["fraction_lines_L_not_psd"] = float(np.mean(np.linalg.eigvalsh(Ls)[:, 0] < 0))
    if "diagnose" in results:
        dg = results["diagnose"]
        summary["diagnose"] = {
            "ill_conditioned": bool(dg.ill_conditioned),
            "limiting_frequency": dg.limiting_frequency,
            "flags": [{"kind": x.kind, "message": x.message} for x in dg.flags],
        }
    if "identify" in results:
        idn = results["identify"]
        name = "C" if args.damping != "structural" else "D"
        lo, hi = idn.interval(name, 0.9)
        summary["identify"] = {
            "mean": np.asarray(idn.mean(name)).tolist(),
            "lo90": np.asarray(lo).tolist(),
            "hi90": np.asarray(hi).tolist(),
            "converged": bool(idn.converged),
        }
        idn.to_netcdf(out / "identification.nc")
    if "criticize" in results:
        cr = results["criticize"]
        summary["criticize"] = {"cause": cr.cause, "report": cr.report()}
    summary["plots"] = _identify_plots(out, f, data, r)
    summary = _json_safe(summary)
    (out / "identify.json").write_text(json.dumps(summary, indent=2))
    (out / "identify.md").write_text(_identify_report(summary))
    summary["ran"].append("write")
    return summary


def _package():
    import bayesdsm

    return bayesdsm


def _identify_plots(out: Path, f: np.ndarray, data, r) -> list[str]:
    from matplotlib.figure import Figure

    from .plotting import matrix_plot, spatial_plot

    files = []
    fig = Figure(figsize=(8, 6), layout="constrained")
    spatial_plot(f, data.H, fig=fig, title=f"|H| ({data.kind}) as assembled")
    files.append(_save(fig, out / "identify_frf.png").name)
    fig = Figure(figsize=(8, 6), layout="constrained")
    spatial_plot(
        f,
        r.L,
        part="real",
        ref=r.L_fit(),
        fig=fig,
        labels=("Imag H⁻¹", "fitted model"),
        title=f"L(ω) = Imag H⁻¹ (N/m) and the {r.damping} fit",
    )
    files.append(_save(fig, out / "identify_L.png").name)
    A = r.C if r.C is not None else r.D
    fig = Figure(figsize=(5.5, 4.4), layout="constrained")
    ax = matrix_plot(A, ax=fig.subplots())
    ax.set_title(("C (N s/m)" if r.C is not None else "D (N/m)") + ", deterministic DSM", fontsize=9)
    files.append(_save(fig, out / "identify_damping.png").name)
    return files


def _identify_report(s: dict) -> str:
    L = [
        "# bayesdsm identify",
        "",
        f"Files: {', '.join(f'`{x}`' for x in s['files'])} ({s['n_records']} FRF records).",
        "",
        f"Matrix: dofs {', '.join(s['dofs'])}, {s['lines']} lines "
        f"{s['band_hz'][0]:g}-{s['band_hz'][1]:g} Hz, {s['kind']}. Convention exp(+jωt).",
        "",
    ]
    L += ["## What was applied", ""] + [f"- {a}" for a in s["applied"]]
    if s["reciprocity_filled"]:
        filled = ", ".join(s["reciprocity_filled"])
        L.append(f"- filled by reciprocity (assumed, not measured): {filled}")
    if s["assembly_notes"] or s["notes"]:
        L += ["", "## Notes", ""] + [f"- {n}" for n in s["assembly_notes"] + s["notes"]]
    L += ["", "## Steps", "", "Ran: " + ", ".join(s["ran"]) + "."]
    if s["not_requested"]:
        L.append("Not run (--skip): " + ", ".join(s["not_requested"]) + ".")
    L += [f"Failed: {k}: {v}" for k, v in s["failed"].items()]
    d = s["dsm"]
    name, A = ("C (N s/m)", d["C"]) if d["C"] is not None else ("D (N/m)", d["D"])
    L += ["", f"## Deterministic DSM ({d['damping']})", "", f"{name}:", "", "```"]
    L += _format_matrix(np.array(A), "{:11.4g}") + [
        "```",
        "",
        f"Lines where L(ω) is not positive semidefinite: {d['fraction_lines_L_not_psd']:.0%} "
        "(a passive structure has none; many suggest a sign, conjugation or mixing problem).",
    ]
    if "diagnose" in s:
        dg = s["diagnose"]
        L += [
            "",
            "## Diagnosis",
            "",
            f"ill-conditioned: {dg['ill_conditioned']}; limiting frequency: {dg['limiting_frequency']}",
        ]
        L += [f"- {x['kind']}: {x['message']}" for x in dg["flags"]]
    if "identify" in s:
        idn = s["identify"]
        L += ["", "## Posterior of the damping matrix (mean, 90 % equal-tailed interval)", "", "```"]
        for key in ("mean", "lo90", "hi90"):
            L += [f"{key:>5} {row}" for row in _format_matrix(np.array(idn[key]), "{:11.4g}")] + [""]
        L += ["```", f"converged: {idn['converged']}"]
    if "criticize" in s:
        L += ["", "## Criticism", "", s["criticize"]["report"]]
    L += ["", "## Files", ""] + [f"- `{p}`" for p in [*s["plots"], "frf.nc", "identify.json"]]
    return "\n".join(L) + "\n"


def cmd_identify(args: argparse.Namespace) -> int:
    """Run the identify chain with a progress bar; print where the outputs went."""
    import sys

    from tqdm import tqdm

    bar = tqdm(
        total=len(IDENTIFY_STEPS),
        desc="bayesdsm identify",
        unit="step",
        file=sys.stderr,
        disable=args.quiet,
        leave=False,
    )
    seen: list[str] = []

    def progress(step: str) -> None:
        if seen:
            bar.update(1)
        seen.append(step)
        bar.set_postfix_str(step)

    try:
        summary = run_identify(args, progress)
    except (ValueError, TypeError, OSError) as exc:
        bar.close()
        print(f"bayesdsm identify: error: {exc}", file=sys.stderr)
        return 1
    bar.update(1)
    bar.close()
    n = len(summary["dofs"])
    for step, why in summary["failed"].items():
        print(f"bayesdsm identify: {step} failed: {why}")
    print(
        f"bayesdsm identify: {n} x {n} matrix ({', '.join(summary['dofs'])}), "
        f"{summary['lines']} lines; "
        f"ran {', '.join(summary['ran'])}"
    )
    print(f"wrote identify.md, identify.json, frf.nc and {len(summary['plots'])} plots to {args.out}")
    return 0


# --------------------------------------------------------------------------- diagnose / advise


def load_frf_file(path: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """Read ``H``, ``freqs`` and the optional ``kind`` from an ``.npz`` file.

    The arrays are named ``H`` (complex, (n_freq, n_out, n_in)) and ``freqs`` (Hz); ``kind``
    (a string: receptance, mobility or accelerance) defaults to receptance. A ``.nc`` file
    is read by :func:`bayesdsm.io.read_netcdf` (an assembled FRF matrix).
    """
    if not path.is_file():
        raise ValueError(f"FILE must be an existing .npz or .nc file; received {str(path)!r}")
    if path.suffix.lower() == ".nc":
        from .io import read_netcdf

        data = read_netcdf(path)
        return np.asarray(data.H), np.asarray(data.freqs), str(data.kind)
    if path.suffix.lower() != ".npz":
        raise ValueError(
            f"FILE must be an .npz file with arrays H and freqs, or a bayesdsm FRF netCDF "
            f"(.nc, e.g. the frf.nc that `bayesdsm identify` writes); received {path.name!r}"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in ("H", "freqs") if k not in data.files]
            if missing:
                raise ValueError(f"{path.name} has no array(s) {missing}; found {data.files}")
            H, f = np.asarray(data["H"]), np.asarray(data["freqs"])
            kind = str(data["kind"]) if "kind" in data.files else "receptance"
    except (OSError, EOFError) as exc:
        raise ValueError(f"FILE {path.name!r} is not a readable .npz file: {exc}") from exc
    return H, f, kind


def _noise_arg(text: str) -> float:
    return _positive_float(text)


def _common_file_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", type=Path, metavar="FILE", help=".npz with arrays H, freqs (, kind)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output directory (default: <FILE stem>_<command> in the current one)",
    )
    p.add_argument(
        "--kind",
        choices=v.KINDS,
        default=None,
        help="override the kind stored in FILE (default: receptance)",
    )
    p.add_argument(
        "--noise",
        type=_noise_arg,
        default=None,
        help="relative noise r (sd r|H|); default: estimated from the data",
    )


def _diagnose_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "diagnose",
        help="singular values, noise floor and flags of a measured FRF matrix",
        description=(
            "Diagnose a square FRF matrix before DSM damping identification "
            "(bayesdsm.diagnose): print a short report, write plots and JSON."
        ),
    )
    _common_file_args(p)
    p.set_defaults(func=cmd_diagnose)


def _advise_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "advise",
        help="rank subsets of the measured dofs by the predicted error of C",
        description=(
            "Which dofs to keep for DSM identification (bayesdsm.advise_dofs): "
            "print the trade-off and a recommendation, write a plot and JSON."
        ),
    )
    _common_file_args(p)
    p.add_argument(
        "--band",
        type=_positive_float,
        nargs=2,
        metavar=("F_LO", "F_HI"),
        default=None,
        help="regression band in Hz (default: all lines)",
    )
    p.add_argument(
        "--sizes",
        type=_nonnegative_int,
        nargs="+",
        default=None,
        help="subset sizes to consider (default: 2 .. n)",
    )
    p.add_argument("--top", type=_nonnegative_int, default=10, help="candidates kept per size")
    p.add_argument(
        "--max-error",
        type=_positive_float,
        default=0.1,
        help="largest predicted relative error of C accepted (default 0.1)",
    )
    p.set_defaults(func=cmd_advise)


def _open(args: argparse.Namespace, command: str) -> tuple[np.ndarray, np.ndarray, str, Path]:
    H, f, kind = load_frf_file(args.file)
    out = args.out if args.out is not None else Path(f"{args.file.stem}_{command}")
    out.mkdir(parents=True, exist_ok=True)
    return H, f, args.kind or kind, out


def _fail(command: str, exc: Exception) -> int:
    import sys

    print(f"bayesdsm {command}: error: {exc}", file=sys.stderr)
    return 2


def _criticize_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "criticize",
        help="what the viscous model gets wrong on a measured FRF matrix, and why",
        description=(
            "Criticise the viscous M, K, C model of a square FRF matrix "
            "(bayesdsm.criticize): fit each candidate effect, compare by PSIS-LOO, "
            "write the markdown report with its plots."
        ),
    )
    _common_file_args(p)
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="seed (default 0)")
    p.add_argument(
        "--window-tau",
        type=_positive_float,
        default=None,
        metavar="TAU_S",
        help="known exponential-window time constant of the test (s); removes "
        "the one effect H alone cannot reveal",
    )
    p.set_defaults(func=cmd_criticize)


def cmd_criticize(args: argparse.Namespace) -> int:
    """Run :func:`bayesdsm.criticize` on FILE; print the cause, write the report and plots."""
    from .criticism import criticize

    settings = None if args.window_tau is None else {"exponential_window_tau_s": args.window_tau}
    try:
        H, f, kind, out = _open(args, "criticize")
        crit = criticize(H, f, kind=kind, noise=args.noise, seed=args.seed, settings=settings)
    except (ValueError, TypeError) as exc:
        return _fail("criticize", exc)
    print(f"bayesdsm criticize: {args.file.name} ({kind}): cause {crit.cause!r}")
    for fd in crit.findings:
        print(
            f"  {fd.effect:<28} dELPD {fd.delta_elpd:9.1f} ± {fd.delta_elpd_se:6.1f}  "
            f"location {fd.location}  estimate {fd.estimate}"
        )
    paths = crit.save(out)
    print(f"wrote {', '.join(Path(p).name for p in paths)} to {out}")
    return 0


def cmd_diagnose(args: argparse.Namespace) -> int:
    """Run :func:`bayesdsm.diagnose` on FILE; print the report, write plots and JSON."""
    from matplotlib.figure import Figure

    from .diagnostics import diagnose, plot_diagnosis

    try:
        H, f, kind, out = _open(args, "diagnose")
        d = diagnose(H, f, kind=kind, noise=args.noise)
    except (ValueError, TypeError) as exc:
        return _fail("diagnose", exc)
    print(f"bayesdsm diagnose: {args.file.name} ({kind})")
    print(d.report())
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax_h, ax_s = fig.subplots(1, 2)
    plot_diagnosis(d, ax=ax_h)
    ax_h.set_title("singular values of H, noise floor and flagged bands", fontsize=9)
    ax_s.semilogy(d.freqs, d.dsm_singular_values, lw=1)
    ax_s.set_xlabel("frequency (Hz)")
    ax_s.set_ylabel("singular values of S = H⁻¹ (N/m)")
    ax_s.set_title("dynamic stiffness: dominated by the weakest singular values of H", fontsize=9)
    png = _save(fig, out / "diagnose_singular_values.png")
    summary = {
        "file": str(args.file),
        "kind": kind,
        "n_dofs": int(d.singular_values.shape[1]),
        "freqs_hz": [float(f[0]), float(f[-1]), int(f.size)],
        "noise_level": d.noise_level,
        "noise_model": d.noise_model,
        "limiting_frequency_hz": d.limiting_frequency,
        "ill_conditioned": d.ill_conditioned,
        "condition_max": float(np.max(d.condition)),
        "flags": [
            {"kind": fl.kind, "message": fl.message, "band_hz": fl.band, "dofs": list(fl.dofs)}
            for fl in d.flags
        ],
        "files": {"singular_values": png.name},
    }
    (out / "diagnose.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {png.name} and diagnose.json to {out}")
    return 0


def cmd_advise(args: argparse.Namespace) -> int:
    """Run :func:`bayesdsm.advise_dofs` on FILE; print the trade-off, write a plot and JSON."""
    from matplotlib.figure import Figure

    from .advisor import MAX_EXHAUSTIVE, advise_dofs, plot_advice

    try:
        H, f, kind, out = _open(args, "advise")
        n = int(np.shape(H)[-1]) if np.ndim(H) == 3 else 0
        sizes = args.sizes if args.sizes is not None else range(2, n + 1)
        count = sum(min(math.comb(n, k), MAX_EXHAUSTIVE) for k in sizes if 0 < k <= n)
        print(f"bayesdsm advise: scoring up to {count} subsets of {n} dofs ...", flush=True)
        adv = advise_dofs(
            H,
            f,
            kind=kind,
            noise=args.noise,
            sizes=args.sizes,
            band=None if args.band is None else tuple(args.band),
            top=args.top,
        )
    except (ValueError, TypeError) as exc:
        return _fail("advise", exc)
    print(f"bayesdsm advise: {args.file.name} ({kind})")
    print(adv.report(args.max_error))
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    plot_advice(adv, ax=fig.subplots())
    png = _save(fig, out / "advise_tradeoff.png")
    rec = adv.recommend(args.max_error)

    def cand(c: object) -> dict[str, object]:
        return {
            "dofs": list(c.dofs),
            "predicted_error": c.predicted_error,
            "limiting_frequency_hz": c.limiting_frequency,
            "coverage": c.coverage,
            "complete_in_band": c.complete_in_band,
            "margin": c.margin,
        }

    summary = {
        "file": str(args.file),
        "kind": kind,
        "band_hz": list(adv.band),
        "noise_level": adv.noise_level,
        "noise_model": adv.noise_model,
        "search": {str(k): s for k, s in adv.search.items()},
        "max_error": args.max_error,
        "recommended": None if rec is None else cand(rec),
        "best_by_size": {str(k): cand(adv.best(k)) for k in sorted(adv.by_size)},
        "ranking": [cand(c) for c in adv.ranking],
        "files": {"tradeoff": png.name},
    }
    (out / "advise.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {png.name} and advise.json to {out}")
    return 0


# --------------------------------------------------------------------------- main

#: Parser registrars, one per subcommand.
SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _demo_parser,
    _diagnose_parser,
    _advise_parser,
    _criticize_parser,
    _identify_parser,
)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="bayesdsm", description="Damping-matrix identification from FRF matrices."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in SUBCOMMANDS:
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bayesdsm`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
