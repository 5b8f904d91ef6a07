"""Command-line interface: ``bayesdsm <subcommand> ...``.

The only module that prints. Each subcommand is a pair of functions: ``_<name>_parser``
registers its arguments on the subparsers and ``cmd_<name>(args) -> int`` runs it; add a
subcommand by writing both and listing the parser function in ``SUBCOMMANDS``. The work
itself (the analysis chain, the files written) is done by :mod:`bayesdsm.pipeline`; a
command parses, calls, and prints.

Exit status (also in ``bayesdsm --help``): :data:`EXIT_CODES`.

- 0: the main result exists (written, with its report).
- 1: ``identify`` could not read, assemble or fit its input; nothing is written (a
  failed run leaves no output folder behind).
- 2: a usage error (every bad flag value is named, in one line), or a bad input file of
  ``diagnose``, ``advise`` or ``criticize``.
- 3: ``identify`` ran but a requested analysis step (diagnose, the posterior, the
  criticism) failed; the other outputs are written and the report says why.
- 4: reserved for a result judged inadequate by its model check (not raised yet:
  :func:`bayesdsm.pipeline.identify_run.adequacy_exit` is the hook).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from . import _validate as v
from . import cliargs
from .pipeline import identify_run

__all__ = ["main", "EXIT_CODES"]

#: Exit status of ``bayesdsm`` (see the module docstring).
EXIT_CODES = {
    0: "the main result exists",
    1: "identify: input could not be read, assembled or fitted (nothing written)",
    2: "usage error, or a bad input file of diagnose / advise / criticize",
    3: "identify: a requested analysis step failed (the rest is written)",
    4: "reserved: the result's model check failed (inadequate)",
}


_positive_float = cliargs.positive_float
_nonnegative_int = cliargs.nonnegative_int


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


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the demo: print C (DSM and posterior) next to the truth; plots and JSON in --out."""
    from .pipeline.demo import run_demo

    s, post = run_demo(args.out, noise=args.noise, seed=args.seed, progress=args.progress)
    f0, f1, n_lines = s["freqs_hz"]
    C_true, C_dsm, C_mean = (np.array(s[k]) for k in ("C_true", "C_dsm", "C_posterior_mean"))
    lo, hi = (np.array(a) for a in s["C_interval_90"])
    print(
        f"bayesdsm demo: {s['system']}, {n_lines} lines {f0:g}-{f1:g} Hz, relative "
        f"noise {args.noise:g} (seed {args.seed}); noise level treated as unknown"
    )
    print(f"posterior: {post!r}")
    print(f"{'element':>8} {'true':>9} {'DSM Eq.4':>9} {'posterior mean':>15}  90 % interval")
    for i, j in zip(*np.triu_indices(C_true.shape[0]), strict=True):
        inside = "" if lo[i, j] <= C_true[i, j] <= hi[i, j] else "  (truth outside)"
        print(
            f"{f'C[{i},{j}]':>8} {C_true[i, j]:9.3f} {C_dsm[i, j]:9.3f} {C_mean[i, j]:15.4f}"
            f"  [{lo[i, j]:.4f}, {hi[i, j]:.4f}]{inside}"
        )
    err = s["relative_error_C"]
    print(
        f"relative Frobenius error of C: DSM regression {err['dsm']:.2e}, "
        f"posterior mean {err['posterior_mean']:.2e}"
    )
    pngs = [name for key, name in s["files"].items() if key != "posterior"]
    print(f"wrote {', '.join(pngs)}, demo_posterior.nc and demo.json to {args.out}")
    return 0


# --------------------------------------------------------------------------- identify


_band = cliargs.frequency


def _identify_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify",
        help="read measured FRF files, assemble the square FRF matrix of --points and identify C",
        description=(
            "Run the chain on measured files: read (Testlab ASCII, UFF 58, bayesdsm netCDF; "
            "units and direction signs applied explicitly), assemble the square matrix of "
            "--points (reciprocity only with --reciprocity), diagnose, identify the damping "
            "(deterministic DSM always; the Bayesian posterior and the criticism unless "
            "skipped), and write a markdown report, plots, JSON and netCDF to --out. "
            "Several --group and/or --points: one job per group x point set, each in "
            "--out/<group folder>__<points>/, with summary.md and summary.json in --out; "
            "job k seeded by child k of SeedSequence(--seed). Exit status: 0 on success; 1 if "
            "reading, assembling or the DSM failed or, with several jobs, if any job failed "
            "or lost an analysis step it was asked for (after writing the other jobs and "
            "the summary, which lists it); 2 for a usage error, or Dask missing for "
            "--workers or --scheduler."
        ),
        epilog="exit status: " + "; ".join(f"{k} {t}" for k, t in EXIT_CODES.items()),
    )
    p.add_argument("files", nargs="*", type=Path, help="FRF files or folders (or --group)")
    p.add_argument(
        "--points",
        nargs="+",
        action="append",
        type=cliargs.point,
        required=True,
        help="point ids (3) or dofs (3:+Z) of the square matrix, in order; repeat --points "
        "for several point sets. Reverse a sensor's direction with a minus: -3, or the "
        "opposite signed axis of the one measured (3:-Z when the files give 3:+Z); its row "
        "and column of H change sign and the dof is reported as 3:-Z",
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
        choices=identify_run.DAMPING,
        default="viscous",
        help="damping model (default viscous)",
    )
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="sampler seed (default 0)")
    p.add_argument(
        "--skip",
        nargs="+",
        choices=identify_run.OPTIONAL_STEPS,
        default=[],
        help="analysis steps not to run (e.g. the slow identify)",
    )
    p.add_argument(
        "--kind",
        choices=v.KINDS,
        default=None,
        help="convert H to this kind (default: the files' own kind)",
    )
    p.add_argument(
        "--window-tau",
        type=_positive_float,
        default=None,
        metavar="TAU_S",
        help="known exponential-window time constant of the test (s), for the criticism",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--group",
        nargs="+",
        action="append",
        type=Path,
        metavar="FILE",
        help="a file group (files or folders) instead of FILES; repeat for several",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help="run several jobs on a new local Dask cluster of N processes (needs bayesdsm[distributed])",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run several jobs on the running Dask cluster at ADDRESS, e.g. tcp://host:8786",
    )
    p.set_defaults(func=cmd_identify)


def _positive_int(text: str) -> int:
    val = _nonnegative_int(text)
    if val < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1; received {text!r}")
    return val


def cmd_identify_many(args: argparse.Namespace, groups: list[list[Path]]) -> int:
    """Every group x point set, each into its own folder, and a summary; print the rows."""
    from .pipeline import campaign

    try:
        jobs = campaign.plan(args, groups, args.points)
        where = campaign.connect(args.workers, args.scheduler)
    except (ValueError, TypeError, ImportError) as exc:
        print(f"bayesdsm identify: error: {exc}", file=sys.stderr)
        return 2
    try:
        with where as executor:
            s = campaign.run(jobs, args.out, executor=executor, progress=not args.quiet)
    except OSError as exc:  # e.g. no scheduler at that address
        print(f"bayesdsm identify: error: {exc}", file=sys.stderr)
        return 1
    for r in s["jobs"]:
        what = f"{r['lines']} lines" if r["status"] == "ok" else f"{r['status']}: {r['message']}"
        print(f"bayesdsm identify: {r['label']}: {what}")
    n_bad = len(s["failures"])
    print(f"wrote {len(jobs)} job folders, summary.md and summary.json to {args.out}; {n_bad} failed")
    return 1 if n_bad else 0


def cmd_identify(args: argparse.Namespace) -> int:
    """Run the identify chain with a progress bar; print where the outputs went."""
    from tqdm import tqdm

    if bool(args.files) == bool(args.group):
        print("bayesdsm identify: error: give FILES or --group, exactly one of them", file=sys.stderr)
        return 2
    groups = args.group or [args.files]
    if len(groups) * len(args.points) > 1:
        return cmd_identify_many(args, groups)
    args = argparse.Namespace(**{**vars(args), "files": groups[0], "points": args.points[0]})

    bar = tqdm(
        total=len(identify_run.STEPS),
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
        summary = identify_run.run(args, progress)
    except (ValueError, TypeError, OSError) as exc:
        bar.close()
        print(f"bayesdsm identify: error: {_one_line(exc)}", file=sys.stderr)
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
    return int(summary["exit_code"])


# --------------------------------------------------------------------------- diagnose / advise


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
        type=_positive_float,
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
    from .pipeline.outputs import load_matrix

    H, f, kind = load_matrix(args.file)
    out = args.out if args.out is not None else Path(f"{args.file.stem}_{command}")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    return H, f, args.kind or kind, out


def _one_line(exc: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(exc).split()) or type(exc).__name__


def _fail(command: str, exc: Exception) -> int:
    print(f"bayesdsm {command}: error: {_one_line(exc)}", file=sys.stderr)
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
    from .diagnostics import diagnose
    from .pipeline.outputs import write_diagnosis

    try:
        H, f, kind, out = _open(args, "diagnose")
        d = diagnose(H, f, kind=kind, noise=args.noise)
    except (ValueError, TypeError) as exc:
        return _fail("diagnose", exc)
    print(f"bayesdsm diagnose: {args.file.name} ({kind})")
    print(d.report())
    s = write_diagnosis(d, out, source=str(args.file), kind=kind)
    print(f"wrote {s['files']['singular_values']} and diagnose.json to {out}")
    return 0


def cmd_advise(args: argparse.Namespace) -> int:
    """Run :func:`bayesdsm.advise_dofs` on FILE; print the trade-off, write a plot and JSON."""
    from .advisor import MAX_EXHAUSTIVE, advise_dofs
    from .pipeline.outputs import write_advice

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
    s = write_advice(adv, out, source=str(args.file), kind=kind, max_error=args.max_error)
    print(f"wrote {s['files']['tradeoff']} and advise.json to {out}")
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
        prog="bayesdsm",
        description="Damping-matrix identification from FRF matrices.",
        epilog="exit status: " + "; ".join(f"{k} {t}" for k, t in EXIT_CODES.items()),
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in SUBCOMMANDS:
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bayesdsm`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    errors = cliargs.collect_errors(args)
    if errors:
        parser.error("; ".join(errors))
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
