"""Command-line interface: ``bayesdsm <subcommand> ...``.

The only module that prints. Each subcommand is a pair of functions: ``_<name>_parser``
registers its arguments on the subparsers and ``cmd_<name>(args) -> int`` runs it; add a
subcommand by writing both and listing the parser function in ``SUBCOMMANDS``. The work
itself (the analysis chain, the files written) is done by :mod:`bayesdsm.pipeline`; a
command parses, calls, and prints.

Exit status (also in ``bayesdsm --help``): :data:`EXIT_CODES`.

- 0: the main result exists (written, with its report); for ``identify``, its model
  check passed too.
- 1: ``identify`` could not read, assemble or fit its input; nothing is written (a
  failed run leaves no output folder behind).
- 2: a usage error (every bad flag value is named, in one line), or a bad input file of
  ``diagnose``, ``advise`` or ``criticize``.
- 3: ``identify`` ran but a requested analysis step (diagnose, the posterior, the
  criticism) failed; the other outputs are written and the report says why.
- 4: ``identify``'s main result is not credible: its model check failed
  (:attr:`bayesdsm.Identification.adequate` is ``False``; with ``--skip identify``, the
  DSM's damping is net negative or the band holds the dof set's limiting frequency).
  Everything is written; the report opens with the verdict, the reasons and what to do.

``diagnose``, ``advise`` and ``criticize`` print the warnings their call raised to
standard error, each distinct message once with its count.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from . import _validate as v
from . import cliargs
from .cli_identify import _identify_parser
from .cliargs import EXIT_CODES
from .cliargs import one_line as _one_line

__all__ = ["main", "EXIT_CODES"]


_positive_float = cliargs.positive_float
_nonnegative_int = cliargs.nonnegative_int


# --------------------------------------------------------------------------- demo


def _demo_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="identify C of the seed's 4-dof chain from a simulated test, with intervals; plot",
        description=(
            "Built-in example: the seed's 4-dof fixed-free chain (k = 1e5 N/m, m = 1 kg, 2 %% "
            "modal damping). A MIMO random test is simulated in the time domain (512 Hz x 8, "
            "decimated through a zero-phase anti-alias filter, sensor noise of r x RMS on "
            "the accelerations) and H1 estimated (Hann, 31 averages, 237 lines 2-120 Hz). "
            "Identifies C by the deterministic DSM regression (bayesdsm.dsm) and by the "
            "posterior (bayesdsm.identify, noise level unknown), and prints both next to "
            "the truth. --iid: the idealised data instead (240 lines 0.5-120 Hz, complex "
            "Gaussian noise of std r|H| per line and element)."
        ),
    )
    p.add_argument("--out", required=True, type=Path, help="output directory for plots and JSON")
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="noise seed (default 0)")
    p.add_argument(
        "--noise", type=_positive_float, default=1e-3, help="relative noise r (default 1e-3 = 0.1 %%)"
    )
    p.add_argument("--iid", action="store_true", help="idealised data: exact FRF plus iid noise r|H|")
    p.add_argument("--progress", action="store_true", help="show the sampler's progress bar")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the demo: print C (DSM and posterior) next to the truth; plots and JSON in --out."""
    from .pipeline.demo import run_demo

    s, post = run_demo(args.out, noise=args.noise, seed=args.seed, iid=args.iid, progress=args.progress)
    C_true, C_dsm, C_mean = (np.array(s[k]) for k in ("C_true", "C_dsm", "C_posterior_mean"))
    lo, hi = (np.array(a) for a in s["C_interval_90"])
    print(f"bayesdsm demo: {s['system']}; {s['data']} (seed {args.seed})")
    print(f"posterior from {s['identified_from']}: {post!r}")
    print(f"{'element':>8} {'true':>9} {'DSM Eq.4':>9} {'posterior mean':>15}  90 % interval")
    for i, j in zip(*np.triu_indices(C_true.shape[0]), strict=True):
        inside = "" if lo[i, j] <= C_true[i, j] <= hi[i, j] else "  (truth outside)"
        print(
            f"{f'C[{i},{j}]':>8} {C_true[i, j]:9.3f} {C_dsm[i, j]:9.3f} {C_mean[i, j]:15.4f}"
            f"  [{lo[i, j]:.4f}, {hi[i, j]:.4f}]{inside}"
        )
    err, big = s["relative_error_C"], s["max_abs_error_C"]
    print(
        f"error of C: DSM regression {err['dsm']:.2e} relative, {big['dsm']:.3g} N s/m "
        f"largest; posterior mean {err['posterior_mean']:.2e}, {big['posterior_mean']:.3g} "
        f"N s/m; {s['covered_90'][0]} of {s['covered_90'][1]} elements inside their "
        "90 % intervals"
    )
    print(post.verdict)
    pngs = [name for key, name in s["files"].items() if key != "posterior"]
    print(f"wrote {', '.join(pngs)}, demo_posterior.nc and demo.json to {args.out}")
    return 0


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


def _fail(command: str, exc: Exception) -> int:
    print(f"bayesdsm {command}: error: {_one_line(exc)}", file=sys.stderr)
    return 2


@contextmanager
def _warnings_once(command: str) -> Iterator[None]:
    """Collect the warnings of the block; print each distinct one once, with its count."""
    from .pipeline.warnlog import counted, recorded

    messages: list[str] = []
    try:
        with recorded() as messages:
            yield
    finally:
        for m in counted(messages):
            print(f"bayesdsm {command}: warning: {_one_line(m)}", file=sys.stderr)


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
        with _warnings_once("criticize"):
            H, f, kind, out = _open(args, "criticize")
            crit = criticize(H, f, kind=kind, noise=args.noise, seed=args.seed, settings=settings)
    except (ValueError, TypeError) as exc:
        return _fail("criticize", exc)
    print(f"bayesdsm criticize: {args.file.name} ({kind}): cause {crit.cause!r}")
    for fd in crit.findings:
        score = (
            f"dELPD {fd.delta_elpd:9.1f} ± {fd.delta_elpd_se:6.1f}"
            if fd.reliable and np.isfinite(fd.delta_elpd)
            else f"dELPD {'— (failed: ' + (fd.note or 'comparison not made') + ')':<18}"
        )
        print(f"  {fd.effect:<28} {score}  location {fd.location}  estimate {fd.estimate}")
    paths = crit.save(out)
    print(f"wrote {', '.join(Path(p).name for p in paths)} to {out}")
    return 0


def cmd_diagnose(args: argparse.Namespace) -> int:
    """Run :func:`bayesdsm.diagnose` on FILE; print the report, write plots and JSON."""
    from .diagnostics import diagnose
    from .pipeline.outputs import write_diagnosis

    try:
        with _warnings_once("diagnose"):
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
        with _warnings_once("advise"):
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
