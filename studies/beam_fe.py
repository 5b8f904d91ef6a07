"""FE beam with leakage and variance errors: the seed's Fig. 15 (Sec. 2.3.2).

The free-free aluminium FE beam (``bayesdsm.fe_beam``, light modal damping, 6 measured
translations) is "tested" by impact: its exact measured FRF matrix is perturbed by the
leakage of a short record and by variance noise, and the dynamic stiffness method is
applied to each. Reported: the spatial plot of ``L(ω) = Imag H⁻¹`` original vs
perturbed (Fig. 15), the singular values with and without leakage (as the seed's Fig. 14
for the chain), the fraction of the band where each diagonal element of ``L`` is
negative, and the relative error of the identified viscous damping matrix.

Leakage model: an ideal unit impulse at t = 0 and a rectangular record of length ``T``
of the acceleration response (a transient from rest); DFT lines ``f_k = k/T``; H1 = A/F
with F = 1. The headline short record uses the package's
``bayesdsm.testsim.leakage_model`` (continuous-time form, full model, then the measured
rows and columns) and the JSON reports its agreement with the closed form written here;
the other cases use the closed form written here, which evaluates only the measured rows
and columns: the package's form synthesises all 98x98 elements from all 196 poles, and
was 7x slower on the short record and 16x slower (9 s against 0.6 s) on the long one
(measured under load), so the study keeps its own form for speed.
The record drops the tail of each mode's impulse response beyond ``T``, which at the
DFT lines (``e^{−jω_k T} = 1``) is exactly

    A_T(ω_k) = A(ω_k) − Σ_r φ_r φ_rᵀ g_r(ω_k),
    g_r(ω) = [p_r² e^{p_r T}/(jω − p_r) − p̄_r² e^{p̄_r T}/(jω − p̄_r)] / (p_r − p̄_r)

with the flexible modes' poles ``p_r = −ζΩ_r + jΩ_r√(1−ζ²)`` (the modal damping of the
beam makes this modal sum exact; rigid-body modes give an impulse in acceleration, fully
inside the record). The receptance is ``A_T/(−ω²)``. Sampling is taken as fast enough
that frequency aliasing is negligible (continuous-time limit of the DFT).

Usage: ``python studies/beam_fe.py --out DIR [--quick]``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from _common import study_args, write_json

import bayesdsm as bd
from bayesdsm.testsim import leakage_model

F_MAX = 720.0  # Hz: rigid-body modes and the first four flexible modes (631 Hz); the
# measured 6x6 H of this incomplete model is near-singular around 790 Hz (its two smallest
# singular values dip there), which caps the usable band of a 6-point DSM
SHORT_T = 0.25  # s: 180 lines of 4 Hz (cf. the seed's 200-line short record)
LONG_T = 2.0  # s: 1440 lines of 0.5 Hz (cf. its 1600-line record)
DAMPED_ZETA = 0.013  # modal damping of the seed's damped (CLD) beam, Sec. 3.2.2.3
NOISE = 1e-3  # relative complex noise r·|H| per element (contract convention)


def leaky_frf(beam: bd.FEBeam, freqs: np.ndarray, T: float) -> np.ndarray:
    """Receptance measured by an impact test with record length ``T`` on lines k/T."""
    s = beam.system
    lam, phi = sla.eigh(s.K, s.M)
    zeta = beam.params["zeta"]
    Om = np.sqrt(lam[2:])  # flexible modes (two rigid-body modes first)
    P = phi[beam.measured][:, 2:]
    p = -zeta * Om + 1j * Om * np.sqrt(1 - zeta**2)
    pb = p.conj()
    jw = 1j * 2 * np.pi * freqs[:, None]
    tail = (p**2 * np.exp(p * T) / (jw - p) - pb**2 * np.exp(pb * T) / (jw - pb)) / (p - pb)
    dA = np.einsum("ir,jr,kr->kij", P, P, tail)
    return beam.frf(freqs) + dA / ((2 * np.pi * freqs) ** 2)[:, None, None]


def leakage_quadrature_check(beam: bd.FEBeam, T: float, lines: np.ndarray) -> float:
    """Max relative difference of the closed-form leakage against direct quadrature.

    The record drops the response tail ``∫_T^∞ a(t) e^{−jωt} dt``; here that integral is
    evaluated by the trapezoid rule on the modal impulse response of element (0, 0), keeping
    the modes whose tail is not negligible (``|e^{pT}| > 1e-9``).
    """
    from scipy.integrate import trapezoid

    s = beam.system
    lam, phi = sla.eigh(s.K, s.M)
    zeta = beam.params["zeta"]
    Om = np.sqrt(lam[2:])
    p = -zeta * Om + 1j * Om * np.sqrt(1 - zeta**2)
    keep = np.abs(np.exp(p * T)) > 1e-9
    p, P = p[keep], phi[beam.measured[0], 2:][keep]
    # a(t) = Σ φ² (p² e^{pt} − c.c.)/(p − p̄) = Σ φ² Im(p² e^{pt}) / Im p; 20 decay times of
    # the slowest mode (e^{-20}); step 0.25/|p|max: trapezoid error (Ω dt)²/12 ≈ 5e-3 on the
    # fastest kept mode, far less on the low modes that dominate the tail.
    t = np.arange(T, T + 20.0 / (zeta * Om[0]), 0.25 / np.abs(p).max())
    a = np.imag(np.exp(np.outer(t, p)) @ (P**2 * p**2 / p.imag))
    w = 2 * np.pi * lines
    tail = trapezoid(a[None, :] * np.exp(-1j * w[:, None] * t[None, :]), t, axis=1)
    closed = (leaky_frf(beam, lines, T) - beam.frf(lines))[:, 0, 0] * w**2
    return float(np.max(np.abs(closed - tail) / np.abs(closed)))


def negative_fraction(L: np.ndarray) -> np.ndarray:
    """Fraction of lines where each diagonal element of L is negative, shape (..., n)."""
    return np.mean(np.diagonal(L, axis1=-2, axis2=-1) < 0, axis=-2)


def c_error(C: np.ndarray, C_ref: np.ndarray) -> np.ndarray:
    """Relative Frobenius error of ``C`` (..., n, n) against ``C_ref``, shape (...)."""
    return np.linalg.norm(C - C_ref, axis=(-2, -1)) / np.linalg.norm(C_ref)


def case_summary(neg: np.ndarray, err: np.ndarray) -> dict:
    """JSON record of one case: ``neg`` (n_real, n) negative fractions, ``err`` (n_real,)."""
    return {
        "negative_diag_fraction": neg.mean(axis=0).tolist(),
        "negative_diag_fraction_mean": float(neg.mean()),
        "C_rel_error_mean": float(err.mean()),
        "C_rel_error_sd": float(err.std(ddof=1)) if err.size > 1 else 0.0,
        "n_realisations": int(err.size),
    }


def analyse(
    beam: bd.FEBeam, T: float, n_real: int, rng: np.random.Generator, use_testsim: bool = False
) -> dict:
    f = np.arange(1, int(round(F_MAX * T)) + 1) / T
    H = beam.frf(f)
    HL = leaky_frf(beam, f, T)
    source = "closed form written in this study"
    agreement = None
    if use_testsim:
        m = beam.measured
        HT = leakage_model(beam.system, f, T)[:, m][:, :, m]
        agreement = float(np.max(np.abs(HT - HL)) / np.max(np.abs(HL)))
        HL, source = HT, "bayesdsm.testsim.leakage_model (continuous-time, transient record)"
    ref = bd.dsm(H, f)
    out: dict = {
        "record_length_s": T,
        "n_lines": int(f.size),
        "df_hz": 1 / T,
        "leakage_source": source,
        "testsim_vs_study_closed_form_max_rel": agreement,
        # incompleteness: how far the exact measured L(ω) is from any ωC
        "exact_viscous_fit_rel_residual": float(
            np.linalg.norm(ref.L - ref.L_fit()) / np.linalg.norm(ref.L)
        ),
        "noise_realisations": "negative fractions from bayesdsm.add_noise batches; "
        "C errors from bayesdsm.monte_carlo (same noise model, "
        "independent realisations)",
    }
    for name, H0 in (("exact", H), ("leakage", HL)):
        r = bd.dsm(H0, f)
        out[name] = case_summary(negative_fraction(r.L)[None], c_error(r.C, ref.C)[None])
    noisy = {}
    for name, H0 in (("noise", H), ("leakage+noise", HL)):
        # the contract's noise: std NOISE·|H0| per line and element (each part /√2)
        noisy[name] = bd.add_noise(H0, bd.noise_std(H0, NOISE), seed=rng, size=n_real)
        mc = bd.monte_carlo(H0, f, level=NOISE, n_real=n_real, seed=rng)
        out[name] = case_summary(
            negative_fraction(np.linalg.inv(noisy[name]).imag), c_error(mc.C, ref.C)
        )
    out["_arrays"] = {"f": f, "H": H, "HL": HL, "HLn": noisy["leakage+noise"][0], "C_ref": ref.C}
    return out


def plot_spatial(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = res["_arrays"]
    f = a["f"]
    L0 = np.linalg.inv(a["H"]).imag
    L1 = np.linalg.inv(a["HLn"]).imag
    n = L0.shape[1]
    fig, axes = plt.subplots(n, n, figsize=(13, 11), sharex=True)
    for i in range(n):
        for j in range(n):
            ax = axes[i, j]
            ax.plot(f, L1[:, i, j], "-", lw=0.8, color="C3", label="leakage + variance")
            ax.plot(f, L0[:, i, j], ":", lw=1.4, color="k", label="original")
            ax.axhline(0.0, color="0.6", lw=0.5)
            lim = 1.5 * max(np.abs(L0[:, i, j]).max(), np.percentile(np.abs(L1[:, i, j]), 80))
            ax.set_ylim(-lim, lim)
            ax.tick_params(labelsize=6)
            if i == n - 1:
                ax.set_xlabel("f (Hz)", fontsize=7)
            if j == 0:
                ax.set_ylabel(f"row {i + 1}", fontsize=7)
            if i == 0:
                ax.set_title(f"col {j + 1}", fontsize=8)
    axes[0, 0].legend(fontsize=6, loc="upper left")
    fig.suptitle(
        f"FE beam, Imag of DSM (N/m): original (dotted) vs leakage (T = {res['record_length_s']} s) "
        f"+ variance ({NOISE:g}·|H|) errors",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_diagonal(res: dict, path: Path, i: int = 1) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = res["_arrays"]
    f = a["f"]
    fig, ax = plt.subplots(figsize=(7, 4))
    styles = [
        ("HLn", "-", "C3", "leakage + variance"),
        ("HL", "--", "C0", "leakage only"),
        ("H", ":", "k", "original"),
    ]
    curves = {key: np.linalg.inv(a[key]).imag[:, i, i] for key, *_ in styles}
    for key, ls, color, label in styles:
        ax.plot(f, curves[key], ls, color=color, lw=1.0, label=label)
    ax.axhline(0.0, color="0.6", lw=0.5)
    lim = 1.3 * max(np.percentile(np.abs(c), 90) for c in curves.values())
    ax.set_ylim(-lim, lim)  # clipped: the leakage spikes near the first mode go far below
    ax.set_xlabel("f (Hz)")
    ax.set_ylabel(f"L_{i + 1}{i + 1}(ω) (N/m)")
    ax.set_title(
        f"diagonal element {i + 1} of L = Imag H⁻¹, record T = {res['record_length_s']} s (y clipped)",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_singular_values(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = res["_arrays"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, key, title in zip(axes, ("H", "HL"), ("original", "with simulated leakage"), strict=True):
        sv = np.linalg.svd(a[key], compute_uv=False)
        ax.semilogy(a["f"], sv, lw=0.9)
        ax.set_title(f"singular values of H: {title}", fontsize=9)
        ax.set_xlabel("f (Hz)")
    axes[0].set_ylabel("singular value (m/N)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    args = study_args(__doc__, argv, seed=2026)
    t0 = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    n_real = 4 if args.quick else 32
    beam = bd.fe_beam(points=6, damping="light")
    fn = beam.system.natural_frequencies()
    short = analyse(beam, SHORT_T, n_real, rng, use_testsim=True)
    long_ = analyse(beam, LONG_T, n_real, rng)
    # The same beam with the damped beam's modal damping level (the seed identified 1.3 %):
    # the seed argues an impact test is acceptable there because the response decays
    # within the record. Viscous modal damping keeps the closed-form leakage exact.
    damped = analyse(bd.fe_beam(points=6, damping="light", zeta=DAMPED_ZETA), SHORT_T, n_real, rng)
    damped.pop("_arrays")
    # The seed's dof-count argument (Figs. 18-21): 12 points against every other one of them.
    b12 = bd.fe_beam(points=12, damping="light")
    b6of12 = bd.FEBeam(b12.system, b12.measured[::2], b12.positions[::2], b12.nodes, b12.params)
    lines = np.array([4.0, 28.0, 68.0, 200.0, 600.0])  # lines of the short record
    check = leakage_quadrature_check(beam, SHORT_T, lines)
    points = {}
    for label, b in (("12_points", b12), ("6_of_12_points", b6of12)):
        r = analyse(b, SHORT_T, n_real, rng)
        a = r.pop("_arrays")
        r["condition_max"] = float(np.linalg.cond(a["H"]).max())
        r["condition_median"] = float(np.median(np.linalg.cond(a["H"])))
        r["positions_m"] = b.positions.tolist()
        points[label] = r
    plot_spatial(short, args.out / "beam_fe_spatial.png")
    plot_singular_values(short, args.out / "beam_fe_singular_values.png")
    plot_diagonal(short, args.out / "beam_fe_diagonal.png")
    for r in (short, long_):
        r["C_ref_diag"] = np.diag(r.pop("_arrays")["C_ref"]).tolist()
    result = {
        "study": "beam_fe",
        "quick": args.quick,
        "seed": args.seed,
        "convention": "exp(+jwt); receptance H = (K - w^2 M + jwC)^-1 of the full FE model, "
        "measured 6x6 sub-matrix; L = Imag H^-1 (PSD if passive)",
        "beam": {k: (list(v) if isinstance(v, tuple) else v) for k, v in beam.params.items()},
        "flexible_natural_frequencies_hz": fn[2:6].tolist(),
        "measured_positions_m": beam.positions.tolist(),
        "band_hz": "lines k/T from 1/T to the largest below f_max_hz",
        "f_max_hz": F_MAX,
        "noise_relative": NOISE,
        "leakage_model": "rectangular truncation of the impulse response at T (ideal impulse, "
        "H1 = A/F, continuous-time DFT limit); per record, see leakage_source",
        "damping_error_reference": "C identified by dsm() from the exact (incomplete) measured "
        "FRF on the same lines; error = ||C - C_ref||_F/||C_ref||_F",
        "leakage_closed_form_vs_quadrature_max_rel": check,
        "leakage_check_lines_hz": lines.tolist(),
        "short_record": short,
        "long_record": long_,
        "damped_short_record": {"zeta": DAMPED_ZETA, **damped},
        "points_comparison_short_record": points,
        "runtime_s": time.perf_counter() - t0,
    }
    write_json(args.out / "beam_fe.json", result)
    s, lg = short, long_
    print(
        f"short record T={SHORT_T}s: negative diag fraction exact "
        f"{s['exact']['negative_diag_fraction_mean']:.3f}, leakage "
        f"{s['leakage']['negative_diag_fraction_mean']:.3f}, leakage+noise "
        f"{s['leakage+noise']['negative_diag_fraction_mean']:.3f}; C error leakage "
        f"{s['leakage']['C_rel_error_mean']:.3f}, noise {s['noise']['C_rel_error_mean']:.3f}"
    )
    print(
        f"long record T={LONG_T}s: negative diag fraction leakage "
        f"{lg['leakage']['negative_diag_fraction_mean']:.3f}; C error leakage "
        f"{lg['leakage']['C_rel_error_mean']:.3f}"
    )
    print(
        f"damped (zeta={DAMPED_ZETA}) T={SHORT_T}s: negative diag fraction leakage "
        f"{damped['leakage']['negative_diag_fraction_mean']:.3f}; C error leakage "
        f"{damped['leakage']['C_rel_error_mean']:.3f}"
    )
    for label, r in points.items():
        print(
            f"{label}: cond max {r['condition_max']:.3g}; noise-only C error "
            f"{r['noise']['C_rel_error_mean']:.3f}, negative diag fraction "
            f"{r['noise']['negative_diag_fraction_mean']:.3f}"
        )
    print(
        f"closed-form leakage vs quadrature: max rel diff {check:.1e}; short record's "
        f"leakage from {short['leakage_source']}"
        + (
            f" (vs this study's form: {short['testsim_vs_study_closed_form_max_rel']:.1e})"
            if short["testsim_vs_study_closed_form_max_rel"] is not None
            else ""
        )
    )
    print(f"wrote {args.out} in {result['runtime_s']:.1f} s")


if __name__ == "__main__":
    main()
