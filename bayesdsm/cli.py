"""Command-line interface: ``bayesdsm <subcommand> ...``.

The only module that prints. Each subcommand is a pair of functions: ``_<name>_parser``
registers its arguments on the subparsers and ``cmd_<name>(args) -> int`` runs it; add a
subcommand by writing both and listing the parser function in ``SUBCOMMANDS``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from . import _validate as v
from .dsm import dsm
from .systems import seed_4dof

__all__ = ["main"]

#: Frequency grid of the built-in demo: 240 lines, 0.5–120 Hz (all four modes).
DEMO_FREQS = (0.5, 120.0, 240)


def relative_noise(H: np.ndarray, r: float, seed: object) -> np.ndarray:
    """``H`` plus complex Gaussian noise of standard deviation ``r·|H|`` per line and element.

    Real and imaginary parts are independent, each with standard deviation
    ``r·|H|/√2`` (the contract's float ``noise`` reading).
    """
    gen = v.rng(seed)
    std = v.noise_std(r, H)
    e = gen.standard_normal((2, *H.shape))
    return H + std / np.sqrt(2.0) * (e[0] + 1j * e[1])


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
        help="identify C of the seed's 4-dof chain from noisy FRFs; print it and plot",
        description=(
            "Built-in example: the seed's 4-dof fixed-free chain (k = 1e5 N/m, m = 1 kg, 2 % "
            "modal damping), 240 lines 0.5-120 Hz, complex Gaussian noise of std r|H| per "
            "line and element, deterministic DSM identification (bayesdsm.dsm)."
        ),
    )
    p.add_argument("--out", required=True, type=Path, help="output directory for plots and JSON")
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="noise seed (default 0)")
    p.add_argument("--noise", type=_positive_float, default=1e-4,
                   help="relative noise r (default 1e-4 = 0.01 %%)")
    p.set_defaults(func=cmd_demo)


def demo_data(noise: float, seed: int) -> dict[str, object]:
    """The demo's system, grid, noisy FRF and identification (no printing, no files)."""
    system = seed_4dof()
    f = np.linspace(*DEMO_FREQS)
    H_true = system.frf(f)
    H = relative_noise(H_true, noise, seed)
    result = dsm(H, f)
    return {"system": system, "freqs": f, "H_true": H_true, "H": H, "result": result}


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the demo: print identified C next to the truth, write plots and JSON."""
    from matplotlib.figure import Figure

    from .plotting import matrix_plot, singular_value_plot, spatial_plot

    d = demo_data(args.noise, args.seed)
    system, f, result = d["system"], d["freqs"], d["result"]
    C_true, C = system.C, result.C
    err = float(np.linalg.norm(C - C_true) / np.linalg.norm(C_true))
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    print(f"bayesdsm demo: {system.name}, {f.size} lines {f[0]:g}-{f[-1]:g} Hz, "
          f"relative noise {args.noise:g} (seed {args.seed}), method: deterministic DSM")
    print(f"{'identified C (N s/m)':<42}|  true C (N s/m)")
    for a, b in zip(_format_matrix(C), _format_matrix(C_true), strict=True):
        print(f"{a:<42}|  {b}")
    print(f"relative Frobenius error of C: {err:.3e}")
    print("element-wise relative error (C - C_true) / |C_true|:")
    for row in _format_matrix((C - C_true) / np.abs(C_true), "{:+9.1e}"):
        print(row)

    files = {}
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    spatial_plot(f, d["H"], ref=d["H_true"], fig=fig, labels=("noisy", "truth"),
                 title="|H| (m/N): noisy FRF vs truth")
    files["frf"] = _save(fig, out / "demo_frf.png")
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    spatial_plot(f, result.L, part="real", ref=system.L(f), fig=fig,
                 labels=("Imag H⁻¹ (noisy)", "ωC true"),
                 title="L(ω) = Imag H⁻¹ (N/m): identified from noisy H vs truth")
    files["L"] = _save(fig, out / "demo_L.png")
    fig = Figure(figsize=(6.2, 4.6), layout="constrained")
    ax = matrix_plot(C, ref=C_true, ax=fig.subplots())
    ax.set_title("C identified (true in parentheses), N s/m", fontsize=9)
    files["C"] = _save(fig, out / "demo_C.png")
    fig = Figure(figsize=(6.2, 4.0), layout="constrained")
    ax = singular_value_plot(f, np.linalg.svd(d["H"], compute_uv=False), ax=fig.subplots())
    ax.set_title("singular values of the noisy H (m/N)", fontsize=9)
    files["sv"] = _save(fig, out / "demo_singular_values.png")

    summary = {
        "system": system.name, "freqs_hz": [float(f[0]), float(f[-1]), int(f.size)],
        "noise": {"reading": "complex Gaussian, std r|H| per line and element", "r": args.noise,
                  "seed": args.seed},
        "C_identified": C.tolist(), "C_true": C_true.tolist(), "relative_error_C": err,
        "files": {k: p.name for k, p in files.items()},
    }
    (out / "demo.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {', '.join(p.name for p in files.values())} and demo.json to {out}")
    return 0


def _save(fig: object, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


# --------------------------------------------------------------------------- main

#: Parser registrars, one per subcommand.
SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (_demo_parser,)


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
