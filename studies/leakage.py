"""Leakage on the seed's 6-dof free-free chain (Figs. 11-14): negative damping, singular values.

The seed (Section 2.3.1) makes leakage by re-sampling a periodic impulse-response record
to a slightly smaller block. This study runs that procedure literally
(``bayesdsm.testsim.seed_leakage``), the same procedure with a real hammer pulse, and the
closed-form truncation model of a transient record (``bayesdsm.testsim.leakage_model``),
and reports, for each, over what fraction of the band each diagonal element of
``L(ω) = Imag H⁻¹`` is negative (it is never negative without leakage: L = ωC), and how
much the singular values of H change (Fig. 14).

    python studies/leakage.py --out DIR [--quick]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _common import study_args, write_json
from matplotlib.figure import Figure

import bayesdsm as bd
from bayesdsm import testsim

FS = 256.0  # Hz: the band 0-128 Hz holds all six modes (the highest at 97 Hz)
FS_HAMMER = 2048.0  # Hz: resolves a 4 ms hammer pulse (8 samples)
BAND = (5.0, 110.0)  # Hz: the band in which L(ω) is examined
SV_BANDS = {"0-20 Hz": (0.0, 20.0), "20-60 Hz": (20.0, 60.0), "60-128 Hz": (60.0, 128.0)}


def in_band(f: np.ndarray, band=BAND) -> np.ndarray:
    return (f > band[0]) & (f < band[1])


def diag_L(H: np.ndarray) -> np.ndarray:
    return np.einsum("kii->ki", np.linalg.inv(H).imag)


def negative_fraction(f: np.ndarray, H: np.ndarray) -> list[float]:
    k = in_band(f)
    return [float(x) for x in (diag_L(H[k]) < 0).mean(axis=0)]


def sv_change(f: np.ndarray, H: np.ndarray, H0: np.ndarray) -> dict:
    sv = np.linalg.svd(H, compute_uv=False)
    sv0 = np.linalg.svd(H0, compute_uv=False)
    rel = np.abs(sv / sv0 - 1)
    return {
        name: [float(x) for x in np.median(rel[(f > lo) & (f <= hi)], axis=0)]
        for name, (lo, hi) in SV_BANDS.items()
    }


def main(argv: list[str] | None = None) -> dict:
    args = study_args(__doc__, argv, quick_help="fewer record lengths in the scan")
    system = bd.seed_6dof()
    fn, zeta = system.modes()
    res: dict = {
        "system": {
            "name": system.name,
            **system.info,
            "natural_frequencies_hz": fn.tolist(),
            "damping_ratios": zeta.tolist(),
        },
        "fs_hz": FS,
        "band_hz": list(BAND),
        "indices": "0-based; diagonal element i is the seed's dof i+1",
        "conventions": (
            "exp(+jwt); L = Imag inv(H) of the receptance, H converted from the simulated "
            "accelerance by 1/(jw)^2 as in the seed (acceleration responses). The seed does not "
            "give fs, block sizes or the band: fs = 256 Hz, 2048 -> 2000 samples ('slightly "
            "smaller block'), band 5-110 Hz are this study's choices; the hammer cases are "
            "sampled at 2048 Hz (a 64 s period cut to T) and analysed in 0-128 Hz."
        ),
    }
    cases = {
        "seed_impulse_2048_to_2000": dict(n=2048, nt=2000, excitation="impulse"),
        "seed_impulse_2048_to_1900": dict(n=2048, nt=1900, excitation="impulse"),
        "seed_impulse_no_truncation": dict(n=2048, nt=2048, excitation="impulse"),
        "hammer_4ms_fs2048_T64s_to_1.5625s": dict(n=131072, nt=3200, excitation="impact"),
        "hammer_4ms_fs2048_T64s_to_3.125s": dict(n=131072, nt=6400, excitation="impact"),
        "hammer_4ms_fs2048_T64s_to_12.5s": dict(n=131072, nt=25600, excitation="impact"),
    }
    out_cases, frfs = {}, {}
    for name, c in cases.items():
        fs = FS if c["excitation"] == "impulse" else FS_HAMMER
        r = testsim.seed_leakage(
            system, fs, c["n"], c["nt"], excitation=c["excitation"], pulse_duration=0.004
        )
        keep = slice(None, -1) if c["nt"] % 2 == 0 else slice(None)  # Nyquist: Re only
        f, H, H0 = r.freqs[keep], r.H[keep], r.H_exact[keep]
        f, H, H0 = f[f < FS / 2], H[f < FS / 2], H0[f < FS / 2]  # the 0-128 Hz band
        frfs[name] = (f, H, H0)
        out_cases[name] = {
            **c,
            "fs_hz": fs,
            "record_length_s": r.record_length_s,
            "n_lines": int(f.size),
            "negative_fraction_with_leakage": negative_fraction(f, H),
            "negative_fraction_without_leakage": negative_fraction(f, H0),
            "max_rel_error_H": float(np.abs(H - H0).max() / np.abs(H0).max()),
            "median_rel_change_singular_values": sv_change(f, H, H0),
        }
    res["seed_procedure"] = out_cases

    # Closed-form truncation of a transient record from rest (no pre-echo, no aliasing).
    step = 0.05 if args.quick else 0.01
    lengths = list(np.round(np.arange(0.25, 8.0 + step / 2, step), 4))
    scan = {}
    for T in lengths:
        f = np.arange(1, int(FS * T) // 2) / T
        H = testsim.leakage_model(system, f, T)
        scan[f"{T:g}"] = negative_fraction(f, H)
    res["closed_form_truncation"] = {
        "model": "leakage_model(system, f, T): continuous-time rectangular truncation at T of the "
        "acceleration impulse response, on the lines k/T",
        "negative_fraction_by_record_length_s": scan,
        "slowest_decay_time_constant_s": float(1 / (zeta[1] * 2 * np.pi * fn[1])),
        "max_negative_fraction_per_1s_window": {
            f"{lo:g}-{lo + 1:g} s": [
                float(x) for x in np.max([v for t, v in scan.items() if lo <= float(t) < lo + 1], axis=0)
            ]
            for lo in range(0, 8)
        },
    }
    res["notes"] = (
        "The literal seed procedure (unit impulse, analytic FRF on the DFT lines) gives negative "
        "diagonal L over most of the band even though the record has nearly decayed: the "
        "band-limited periodic record rings ahead of each impulse (~1/n), and the re-sampling "
        "cuts that ringing. With a hammer pulse (4 ms half-sine at 2048 Hz) only records shorter than "
        "the decay (1.5 s time constant of mode 1) leak; the closed form shows the same "
        "dependence on T. The fraction oscillates with T: the bias of each mode carries the "
        "factor 1 - exp(lambda_r T), whose phase is that of the mode at the cut; its envelope "
        "decays like exp(-T/1.5 s)."
    )
    write_json(args.out / "leakage.json", res)
    plot(args.out, frfs, scan, res)
    return res


def plot(out: Path, frfs: dict, scan: dict, res: dict) -> None:
    f, H, H0 = frfs["seed_impulse_2048_to_2000"]
    fh, Hh, _ = frfs["hammer_4ms_fs2048_T64s_to_1.5625s"]
    fig = Figure(figsize=(12, 7), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True)
    L, L0, Lh = diag_L(H), diag_L(H0), diag_L(Hh)
    for i, ax in enumerate(axes.flat):
        ax.plot(f, L0[:, i], "k--", lw=1, label="original (ωC)")
        ax.plot(f, L[:, i], "C3", lw=0.8, label="seed procedure, 2048→2000")
        ax.plot(fh, Lh[:, i], "C0", lw=0.8, label="hammer, T = 1.56 s")
        ax.axhline(0, color="0.6", lw=0.5)
        ax.set_title(f"L[{i},{i}] (seed dof {i + 1})")
        ax.set_xlim(*BAND)
        ax.set_ylim(-3 * np.abs(L0[:, i]).max(), 3 * np.abs(L0[:, i]).max())
    for ax in axes[-1]:
        ax.set_xlabel("frequency (Hz)")
    for ax in axes[:, 0]:
        ax.set_ylabel("Imag H⁻¹ (N/m)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("6-dof free-free chain: diagonal of L(ω) with and without leakage (cf. Figs. 12-13)")
    fig.savefig(out / "leakage_L_diagonal.png", dpi=100)

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, HH, title in [(axes[0], H0, "(a) original"), (axes[1], H, "(b) with simulated leakage")]:
        ax.semilogy(f, np.linalg.svd(HH, compute_uv=False))
        ax.set_title(title)
        ax.set_xlabel("frequency (Hz)")
        ax.set_xlim(0, 128)
    axes[0].set_ylabel("singular values of H (m/N)")
    fig.suptitle("Singular values of the receptance matrix, seed procedure 2048→2000 (cf. Fig. 14)")
    fig.savefig(out / "leakage_singular_values.png", dpi=100)

    fig = Figure(figsize=(6.5, 4), layout="constrained")
    ax = fig.subplots()
    T = np.array([float(t) for t in scan])
    frac = np.array(list(scan.values()))
    # The fraction oscillates with the phase of mode 1 at the cut (period 1/26 s): show
    # its maximum and mean over bins of 0.2 s. The chain is symmetric: L[i,i] = L[5-i,5-i].
    edges = np.arange(T.min(), T.max() + 0.2, 0.2)
    idx = np.digitize(T, edges)
    centres = np.array([T[idx == b].mean() for b in np.unique(idx)])
    for i in range(3):
        mx = np.array([frac[idx == b, i].max() for b in np.unique(idx)])
        mean = np.array([frac[idx == b, i].mean() for b in np.unique(idx)])
        ax.plot(centres, mx, "-", color=f"C{i}", label=f"L[{i},{i}] = L[{5 - i},{5 - i}]: max per 0.2 s")
        ax.plot(centres, mean, "--", color=f"C{i}", lw=0.8, label="  mean per 0.2 s")
    tc = res["closed_form_truncation"]["slowest_decay_time_constant_s"]
    ax.axvline(tc, color="0.5", ls=":", label="mode-1 decay time 1/(ζω)")
    ax.set_xlabel("record length T (s)")
    ax.set_ylabel("fraction of 5-110 Hz with L[i,i] < 0")
    ax.set_title("Closed-form truncation model")
    ax.legend(fontsize=7)
    fig.savefig(out / "leakage_fraction_vs_T.png", dpi=100)


if __name__ == "__main__":
    main()
