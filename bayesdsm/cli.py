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

from .dsm import dsm
from .noise import add_noise, noise_std
from .posterior import identify
from .systems import seed_4dof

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
    p.add_argument("--noise", type=_positive_float, default=1e-3,
                   help="relative noise r (default 1e-3 = 0.1 %%)")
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

    print(f"bayesdsm demo: {system.name}, {f.size} lines {f[0]:g}-{f[-1]:g} Hz, relative "
          f"noise {args.noise:g} (seed {args.seed}); noise level treated as unknown")
    print(f"posterior: {post!r}")
    print(f"{'element':>8} {'true':>9} {'DSM Eq.4':>9} {'posterior mean':>15}  90 % interval")
    for i, j in zip(*np.triu_indices(system.n), strict=True):
        inside = "" if lo[i, j] <= C_true[i, j] <= hi[i, j] else "  (truth outside)"
        print(f"{f'C[{i},{j}]':>8} {C_true[i, j]:9.3f} {C_dsm[i, j]:9.3f} {C_mean[i, j]:15.4f}"
              f"  [{lo[i, j]:.4f}, {hi[i, j]:.4f}]{inside}")
    print(f"relative Frobenius error of C: DSM regression {rel(C_dsm):.2e}, "
          f"posterior mean {rel(C_mean):.2e}")

    files = {}
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    spatial_plot(f, d["H"], ref=d["H_true"], fig=fig, labels=("noisy", "truth"),
                 title="|H| (m/N): noisy FRF vs truth")
    files["frf"] = _save(fig, out / "demo_frf.png")
    w = 2 * np.pi * f
    L_draws = w[None, :, None, None] * post.draws("C")[:, None]
    band = tuple(np.quantile(L_draws, [0.05, 0.95], axis=0))
    half = (band[1] - band[0]) / 2 / np.maximum(np.abs(system.L(f)), 1e-300)
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    spatial_plot(f, result.L, part="real", ref=system.L(f), band=band, fig=fig,
                 labels=("Imag H⁻¹ (noisy)", "ωC true"),
                 title="L(ω) (N/m): Imag H⁻¹ of the noisy H, truth, posterior 90 % band of ωC "
                       f"(median half-width {np.median(half):.1e} of |ωC|; y clipped to truth)")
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
        "system": system.name, "freqs_hz": [float(f[0]), float(f[-1]), int(f.size)],
        "noise": {"reading": "complex Gaussian, std r|H| per line and element", "r": args.noise,
                  "seed": args.seed, "treated_as": "unknown (noise_scale sampled)"},
        "C_true": C_true.tolist(), "C_dsm": C_dsm.tolist(), "C_posterior_mean": C_mean.tolist(),
        "C_interval_90": [lo.tolist(), hi.tolist()],
        "relative_error_C": {"dsm": rel(C_dsm), "posterior_mean": rel(C_mean)},
        "converged": post.converged, "rhat_max": post.rhat_max, "ess_min": post.ess_min,
        "files": {k: p.name for k, p in files.items()} | {"posterior": "demo_posterior.nc"},
    }
    (out / "demo.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {', '.join(p.name for p in files.values())}, demo_posterior.nc and demo.json "
          f"to {out}")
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
