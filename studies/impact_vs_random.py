"""Impact against MIMO random testing, short against long records (the seed's 200 vs 1600 lines).

Measured by the error of the damping identified by ``bayesdsm.dsm`` (viscous model, band
5-110 Hz) on the seed's 6-dof free-free chain (C = 5e-5 K, modal damping 0.4-1.5 %) and a
more damped variant (C = 2e-4 K, 1.6-6.1 %) that stands in for the seed's damped beam.

- Impact: a roving 4 ms half-sine hammer pulse at each dof, sampled at 2048 Hz (the pulse
  spans 8 samples), the response over the record length T only (the exact periodic
  response of a 64 s period, so the structure is at rest at each hit, cut to T), H1 with
  a rectangular window (no exponential window, as in the seed). T = 1.5625 s or 12.5 s:
  200 or 1600 lines in 0-128 Hz. (At 256 Hz a 12 ms pulse spans 3 samples and the
  band-limited representation of its response, cut at T, adds a 29 % damping error by
  itself: the study avoids that artefact.)
- MIMO random: six uncorrelated random forces, white in 0-128 Hz (fs = 256 Hz), the
  exact steady-state response (``testsim.periodic_response`` of the whole record), Hann
  window, 50 % overlap, H1 with ``n_avg`` averages of the same segment lengths T.
- Pseudo-random (periodic, rect window): the leakage-free reference.

Noise: optionally white Gaussian noise on every response channel with standard
deviation 1e-3 × that channel's RMS over the test (60 dB SNR), generated in the study.

    python studies/impact_vs_random.py --out DIR [--quick]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.linalg as sla
from _common import study_args, write_json
from matplotlib.figure import Figure

import bayesdsm as bd
from bayesdsm import testsim

FS = 256.0
FS_IMPACT = 2048.0
BAND = (5.0, 110.0)
LINES = (200, 1600)
NOISE = 1e-3
SEED = 20261214
FLOOR = 1e-5  # bars below this (round-off) are drawn at it, with their value written
SYSTEMS = {"seed_6dof (C=5e-5 K)": 5e-5, "damped 6dof (C=2e-4 K)": 2e-4}


def to_receptance(f: np.ndarray, A: np.ndarray) -> np.ndarray:
    return A / (-((2 * np.pi * f) ** 2))[:, None, None]


def add_noise(y: np.ndarray, gen: np.random.Generator, level: float) -> np.ndarray:
    if level == 0:
        return y
    rms = np.sqrt(np.mean(y**2, axis=-2, keepdims=True))
    return y + level * rms * gen.standard_normal(y.shape)


def impact_test(system, n, gen, noise):
    m = system.n
    q = int(FS_IMPACT / FS)
    n0 = int(64 * FS_IMPACT)  # 64 s: the response has died out (e^-43) before the next hit
    force = testsim.impact(n0, FS_IMPACT, duration=0.004, n_in=m)
    acc = testsim.periodic_response(system, force, FS_IMPACT, output="acceleration")
    acc = add_noise(acc[:, : n * q], gen, noise)
    est = bd.estimate_frf(force[:, : n * q], acc, FS_IMPACT, window="rect")
    return est.freqs, to_receptance(est.freqs, est.H), 1


def random_test(system, n, n_avg, gen, noise):
    m = system.n
    total = n * (n_avg + 1) // 2
    force = testsim.random(total, FS, n_in=m, seed=gen)
    acc = add_noise(testsim.periodic_response(system, force, FS, output="acceleration"), gen, noise)
    est = bd.estimate_frf(force, acc, FS, window="hann", nperseg=n, overlap=0.5)
    return est.freqs, to_receptance(est.freqs, est.H), est.n_averages


def pseudo_random_test(system, n, gen, noise):
    m = system.n
    force = testsim.pseudo_random(n, FS, n_in=m, n_blocks=2 * m, band=(0.5, 120.0), seed=gen)
    acc = add_noise(testsim.periodic_response(system, force, FS, output="acceleration"), gen, noise)
    est = bd.estimate_frf(force, acc, FS, window="rect")
    return est.freqs, to_receptance(est.freqs, est.H), est.n_averages


def damping_errors(system, f, H) -> dict:
    k = (f > BAND[0]) & (f < BAND[1])
    r = bd.dsm(H[k], f[k])
    lam, phi = sla.eigh(system.K, system.M)
    el = lam > 1e-6 * lam.max()
    w, phi = np.sqrt(lam[el]), phi[:, el]
    zeta_true = np.einsum("ir,ij,jr->r", phi, system.C, phi) / (2 * w)
    zeta_id = np.einsum("ir,ij,jr->r", phi, r.C, phi) / (2 * w)
    diag = np.einsum("kii->ki", r.L)
    return {
        "C_rel_frobenius_error": float(np.linalg.norm(r.C - system.C) / np.linalg.norm(system.C)),
        "modal_zeta_true": zeta_true.tolist(),
        "modal_zeta_identified": zeta_id.tolist(),
        "modal_zeta_rel_error": (zeta_id / zeta_true - 1).tolist(),
        "negative_diag_L_fraction": (diag < 0).mean(axis=0).tolist(),
        "_C": r.C,
        "_L": r.L,
        "_f": f[k],
    }


def main(argv: list[str] | None = None) -> dict:
    args = study_args(__doc__, argv, quick_help="30 random averages instead of 120")
    n_avg = 30 if args.quick else 120
    gen = np.random.default_rng(SEED)
    res: dict = {
        "fs_hz": FS,
        "fs_impact_hz": FS_IMPACT,
        "band_hz": list(BAND),
        "lines": list(LINES),
        "seed": SEED,
        "random_averages_requested": n_avg,
        "noise_levels": [0.0, NOISE],
        "conventions": (
            "exp(+jwt); accelerations simulated, converted to receptance by 1/(jw)^2; the "
            "damping error is that of bayesdsm.dsm(viscous) in the band; modal zeta = "
            "phi_r^T C phi_r / (2 w_r) with the true mass-normalised elastic modes. The seed's "
            "200/1600 numbers are its measured damped beam's; here they are the line counts "
            "N/2 of records of N = 400 and 3200 samples at 256 Hz (T = 1.5625 s, 12.5 s)."
        ),
        "results": {},
    }
    keep = {}
    for sname, cr in SYSTEMS.items():
        system = bd.seed_6dof(c_ratio=cr)
        fn, zeta = system.modes()
        rs = {
            "natural_frequencies_hz": fn.tolist(),
            "damping_ratios": zeta.tolist(),
            "mode1_decay_time_s": float(1 / (zeta[1] * 2 * np.pi * fn[1])),
        }
        for noise in (0.0, NOISE):
            for lines in LINES:
                n = 2 * lines
                for test in ("impact", "random_hann", "pseudo_random"):
                    if test == "impact":
                        f, H, na = impact_test(system, n, gen, noise)
                    elif test == "random_hann":
                        f, H, na = random_test(system, n, n_avg, gen, noise)
                    else:
                        f, H, na = pseudo_random_test(system, n, gen, noise)
                    e = damping_errors(system, f, H)
                    keep[(sname, noise, lines, test)] = (e.pop("_f"), e.pop("_L"), e.pop("_C"))
                    rs[f"noise={noise:g} lines={lines} {test}"] = {"n_averages": int(na), **e}
        res["results"][sname] = rs
    write_json(args.out / "impact_vs_random.json", res)
    plot(args.out, res, keep)
    return res


def plot(out: Path, res: dict, keep: dict) -> None:
    tests = ("impact", "random_hann", "pseudo_random")
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (sname, rs) in zip(axes, res["results"].items(), strict=True):
        labels, x = [], 0
        for noise in res["noise_levels"]:
            for lines in res["lines"]:
                for j, test in enumerate(tests):
                    err = rs[f"noise={noise:g} lines={lines} {test}"]["C_rel_frobenius_error"]
                    ax.bar(
                        x + j * 0.27,
                        max(err, FLOOR),
                        width=0.27,
                        color=f"C{j}",
                        label=test if x == 0 else None,
                    )
                    if err < FLOOR:
                        ax.text(
                            x + j * 0.27,
                            FLOOR * 1.3,
                            f"{err:.0e}",
                            rotation=90,
                            ha="center",
                            va="bottom",
                            fontsize=7,
                        )
                labels.append(f"{lines} lines\nnoise {noise:g}")
                x += 1
        ax.set_xticks(np.arange(x) + 0.27, labels, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylim(FLOOR, 10)
        ax.set_title(sname)
    axes[0].set_ylabel("‖C_id − C‖ / ‖C‖")
    axes[0].legend(fontsize=8)
    fig.suptitle("Damping error of DSM identification: impact vs MIMO random (Hann), 200 vs 1600 lines")
    fig.savefig(out / "impact_vs_random_error.png", dpi=100)

    fig = Figure(figsize=(11, 6.5), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for row, sname in enumerate(res["results"]):
        for col, lines in enumerate(res["lines"]):
            ax = axes[row, col]
            for j, test in enumerate(tests):
                f, L, _ = keep[(sname, 0.0, lines, test)]
                ax.plot(f, L[:, 1, 1], color=f"C{j}", lw=0.8, label=test)
            f, L, _ = keep[(sname, 0.0, lines, "pseudo_random")]
            ax.axhline(0, color="0.6", lw=0.5)
            lim = 3 * np.abs(L[:, 1, 1]).max()
            ax.set_ylim(-lim, lim)
            ax.set_title(f"{sname}, {lines} lines, no noise", fontsize=9)
            ax.set_ylabel("L[1,1] (N/m)")
    for ax in axes[-1]:
        ax.set_xlabel("frequency (Hz)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Second diagonal element of L(ω) = Imag H⁻¹ (cf. the seed's Figs. 13, 22)")
    fig.savefig(out / "impact_vs_random_L11.png", dpi=100)


if __name__ == "__main__":
    main()
