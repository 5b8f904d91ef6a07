"""The apparent damping an exponential window adds to an impact test, against its closed form.

A window ``w(t) = exp(−t/τ)`` (σ = 1/τ) on force and response multiplies the impulse
response by it, so the H1 estimate is the measured FRF at ``s + σ``: every pole moves by
``−σ`` and a mode gains ``Δζ_r ≈ σ/ω_r`` (exact: ``testsim.exponential_window_damping``).
What DSM then identifies depends on the measured quantity:

- displacement (receptance measured): ``H(s + σ)`` is the FRF of
  ``(M, C + 2σM, K + σC + σ²M)``, so DSM returns ``C + 2M/τ`` exactly (mass-proportional).
- acceleration, converted to receptance by ``1/(jω)²``: ``((s + σ)/s)² H(s + σ)``, whose
  ``L(ω)`` is not ``ωC'`` (the mass term cancels and a ``~2σK/ω`` term appears). Its poles
  are still shifted by ``−σ``, but the DSM viscous fit returns a C that differs from
  ``C + 2M/τ``; the closed form of that fit is ``dsm`` of the formula above.

Impact tests (roving 4 ms half-sine hammer, fs = 2048 Hz, the exact response of a 64 s
period cut to the record length T), H1 with the window on both channels, ``bayesdsm.dsm``
(viscous, 5-110 Hz). Part A: the seed's 4-dof grounded chain measured in displacement.
Part B: the seed's 6-dof free-free chain measured in acceleration (as in the seed).

    python studies/window_damping.py --out DIR [--quick]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _common import study_args, write_json
from matplotlib.figure import Figure

import bayesdsm as bd
from bayesdsm import testsim

FS = 2048.0
BAND = (5.0, 110.0)
END_VALUES = (0.5, 0.2, 0.05, 0.01)  # window value at the end of the record, e^{−T/τ}


PARTS = {
    "A: seed_4dof, displacement": ("seed_4dof", "displacement", (0.5, 4.0), (0.25, 0.5, 1.0, 4.0)),
    "B: seed_6dof, acceleration": ("seed_6dof", "acceleration", (2.0, 12.5), (1.0, 2.0, 4.0, 12.5)),
}


def impact_data(system, T, output):
    n0, n = int(64 * FS), int(T * FS)
    force = testsim.impact(n0, FS, duration=0.004, n_in=system.n)
    y = testsim.periodic_response(system, force, FS, output=output)
    return force[:, :n], y[:, :n]


def receptance(f, H, output):
    p = {"displacement": 0, "acceleration": 2}[output]
    return H / ((2j * np.pi * f) ** p)[:, None, None]


def closed_form_frf(system, f, tau, output):
    """The windowed receptance: H(s + σ), times ((s + σ)/s)² when acceleration is measured."""
    sig = 1 / tau
    shifted = bd.System(
        system.M, system.K + sig * system.C + sig**2 * system.M, system.C + 2 * sig * system.M
    )
    H = shifted.frf(f)
    if output == "acceleration":
        s = 2j * np.pi * f
        H = (((s + sig) / s) ** 2)[:, None, None] * H
    return H


def elastic_modes(r) -> tuple[np.ndarray, np.ndarray]:
    """Damped modes (Hz, ζ) of an identified (M, C, K) above the band's lower edge."""
    fn, z = bd.System(r.M, r.K, r.C).modes()
    keep = fn > BAND[0]
    return fn[keep], z[keep]


def rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def run_part(system, output, lengths):
    fn_all, z_all = system.modes()
    el = fn_all > BAND[0]
    fn, zeta = fn_all[el], z_all[el]
    cases, curves = [], []
    for T in lengths:
        force, y = impact_data(system, T, output)
        for end in (None, *END_VALUES):
            tau = None if end is None else float(T / np.log(1 / end))
            est = bd.estimate_frf(force, y, FS, window="rect" if tau is None else ("exponential", tau))
            k = (est.freqs > BAND[0]) & (est.freqs < BAND[1])
            f = est.freqs[k]
            r = bd.dsm(receptance(f, est.H[k], output), f)
            f_app, z_app = elastic_modes(r)
            case = {
                "record_length_s": T,
                "tau_s": tau,
                "window_end_value": end,
                "zeta_identified": z_app.tolist(),
                "freq_identified_hz": f_app.tolist(),
                "C_rel_error_vs_true": rel(r.C, system.C),
            }
            if tau is not None:
                f_cf, z_cf = testsim.exponential_window_damping(fn, zeta, tau)
                C_cf = bd.dsm(closed_form_frf(system, f, tau, output), f).C
                case.update(
                    {
                        "zeta_poles_closed_form": z_cf.tolist(),
                        "added_zeta_poles_closed_form": (z_cf - zeta).tolist(),
                        "added_zeta_first_order": (1 / (tau * 2 * np.pi * fn)).tolist(),
                        "added_zeta_identified": (z_app - zeta).tolist()
                        if z_app.size == zeta.size
                        else None,
                        "C_closed_form_rel_diff_vs_C_plus_2M_over_tau": rel(
                            C_cf, system.C + 2 * system.M / tau
                        ),
                        "C_rel_error_vs_closed_form": rel(r.C, C_cf),
                        "C_corrected_rel_error_vs_true": rel(r.C - (C_cf - system.C), system.C),
                    }
                )
                curves.append((T, tau, z_app, z_cf, f_app))
            cases.append(case)
    return (
        {"natural_frequencies_hz": fn.tolist(), "damping_ratios": zeta.tolist(), "cases": cases},
        curves,
        fn,
        zeta,
    )


def main(argv: list[str] | None = None) -> dict:
    args = study_args(__doc__, argv, quick_help="two record lengths per part, not four")
    res: dict = {
        "fs_hz": FS,
        "band_hz": list(BAND),
        "window_end_values": list(END_VALUES),
        "pulse": "half-sine, 4 ms, roving over all dofs",
        "conventions": (
            "exp(+jwt); window exp(-t/tau) on force and response from the record start, "
            "tau = T/ln(1/end_value); zeta_identified = damped modes of the DSM-identified "
            "(M, C, K); zeta_poles_closed_form = exact pole shift lambda - 1/tau; "
            "C_closed_form = dsm of the closed-form windowed receptance; corrected C = "
            "C_id - (C_closed_form - C)."
        ),
        "parts": {},
    }
    figs = {}
    for name, (sysname, output, quick_T, full_T) in PARTS.items():
        system = getattr(bd, sysname)()
        part, curves, fn, zeta = run_part(system, output, quick_T if args.quick else full_T)
        res["parts"][name] = {"system": system.name, "measured": output, **part}
        figs[name] = (curves, fn, zeta, part)
    write_json(args.out / "window_damping.json", res)
    plot(args.out, figs)
    return res


def plot(out: Path, figs: dict) -> None:
    for tag, (name, (curves, fn, zeta, part)) in zip("AB", figs.items(), strict=True):
        Ts = sorted({c[0] for c in curves})
        fig = Figure(figsize=(4.2 * len(Ts) + 1, 4.2), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, len(Ts), sharey=True))
        for ax, T in zip(axes, Ts, strict=True):
            ax.semilogy(fn, 100 * zeta, "ko-", label="true ζ")
            for j, (_, tau, z_app, z_cf, f_app) in enumerate(c for c in curves if c[0] == T):
                ax.semilogy(
                    fn, 100 * z_cf, "-", color=f"C{j}", lw=1, label=f"pole shift, τ = {tau:.3g} s"
                )
                ax.semilogy(f_app, 100 * z_app, "x", color=f"C{j}", ms=7)
            ax.set_title(f"T = {T:g} s  (× = DSM-identified)", fontsize=9)
            ax.set_xlabel("natural frequency (Hz)")
        axes[0].set_ylabel("modal damping ratio (%)")
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{name}: damping added by exp(−t/τ), identified vs closed form (ζ ≤ 0 not drawn)")
        fig.savefig(out / f"window_damping_{tag}_zeta.png", dpi=100)

        fig = Figure(figsize=(6.5, 4), layout="constrained")
        ax = fig.subplots()
        for j, T in enumerate(Ts):
            cases = [c for c in part["cases"] if c["record_length_s"] == T and c["tau_s"]]
            x = [c["window_end_value"] for c in cases]
            ax.loglog(
                x,
                [c["C_rel_error_vs_true"] for c in cases],
                "o-",
                color=f"C{j}",
                label=f"T = {T:g} s: C_id vs true C",
            )
            ax.loglog(
                x,
                [c["C_rel_error_vs_closed_form"] for c in cases],
                "^-.",
                color=f"C{j}",
                label=f"T = {T:g} s: C_id vs closed form",
            )
            ax.loglog(
                x,
                [c["C_corrected_rel_error_vs_true"] for c in cases],
                "s--",
                color=f"C{j}",
                label=f"T = {T:g} s: corrected C_id vs true C",
            )
            rect = [c for c in part["cases"] if c["record_length_s"] == T and not c["tau_s"]][0]
            ax.axhline(
                rect["C_rel_error_vs_true"],
                color=f"C{j}",
                ls=":",
                lw=1,
                label=f"T = {T:g} s: rectangular window",
            )
        ax.set_xlabel(r"window value at the end of the record, $e^{-T/\tau}$")
        ax.set_ylabel("relative Frobenius error of C")
        ax.set_title(name, fontsize=9)
        ax.invert_xaxis()
        ax.legend(fontsize=6)
        fig.savefig(out / f"window_damping_{tag}_C_error.png", dpi=100)


if __name__ == "__main__":
    main()
