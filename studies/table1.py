"""Table 1 of the seed: rebuild the 4-dof chain (Fig. 5) and its damping matrix.

The seed states k = 2·10⁵ N/m, m = 1 kg and a viscous C giving every mode 2 % damping.
This study builds C for that and for the alternative parameter sets that could explain
Table 1, in two independent ways (closed-form modes of the uniform fixed-free chain, and
``bayesdsm.modal_damping`` on ``bayesdsm.chain``), and tells them apart with the one other
number the seed gives for this system: the limiting frequency of the 2-dof reduced model
(dofs 2 and 4, 1-based), "around 70 Hz" (lowest anti-resonance of the smallest singular
value of the reduced FRF matrix).

    python studies/table1.py --out DIR [--quick]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _common import study_args, write_json
from matplotlib.figure import Figure

import bayesdsm as bd
from bayesdsm.plotting import matrix_plot, singular_value_plot

#: The seed's Table 1, N s/m.
TABLE1 = np.array(
    [
        [17.2, -4.9, -0.9, -0.4],
        [-4.9, 16.3, -5.4, -1.3],
        [-0.9, -5.4, 15.8, -6.3],
        [-0.4, -1.3, -6.3, 10.9],
    ]
)
#: Half a unit of Table 1's last printed digit.
ROUNDING = 0.05
#: The reduced model of Figs. 9-10: dofs 2 and 4 in the seed's 1-based numbering.
REDUCED = [1, 3]
#: The seed's stated limiting frequency of the reduced model (Fig. 9 / Sec. 2.2.3).
SEED_LIMITING_HZ = 70.0

CANDIDATES = {
    "stated: k=2e5, m=1, zeta=2%": (2e5, 1.0, 0.02),
    "k*m=1e5: k=1e5, m=1, zeta=2%": (1e5, 1.0, 0.02),
    "k=2e5, m=1, zeta=2%/sqrt2": (2e5, 1.0, 0.02 / np.sqrt(2.0)),
    "k*m=1e5: k=2e5, m=0.5, zeta=2%": (2e5, 0.5, 0.02),
}
PREFERRED = "k*m=1e5: k=1e5, m=1, zeta=2%"


def closed_form_C(k: float, m: float, zeta: float, n: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """C and the natural frequencies (Hz) of a uniform fixed-free chain, from closed forms.

    Modes: θ_r = (2r−1)π/(2n+1), Ω_r = 2√(k/m) sin(θ_r/2), φ_r(i) = sin(iθ_r), i = 1..n.
    With unit-norm φ̂_r, ``C = M Φ diag(2ζΩ) Φᵀ M = m Σ_r 2ζΩ_r φ̂_r φ̂_rᵀ``.
    """
    r = np.arange(1, n + 1)
    theta = (2 * r - 1) * np.pi / (2 * n + 1)
    Om = 2.0 * np.sqrt(k / m) * np.sin(theta / 2.0)
    phi = np.sin(np.outer(np.arange(1, n + 1), theta))
    phi /= np.linalg.norm(phi, axis=0)
    C = m * (phi * (2.0 * zeta * Om)) @ phi.T
    return C, Om / (2 * np.pi)


def limiting_frequency(system: bd.System, f: np.ndarray) -> tuple[float | None, np.ndarray]:
    """Lowest local minimum of the smallest singular value of the reduced 2×2 FRF."""
    H = system.frf(f)[:, REDUCED][:, :, REDUCED]
    sv = np.linalg.svd(H, compute_uv=False)
    s = sv[:, -1]
    mins = np.flatnonzero((s[1:-1] < s[:-2]) & (s[1:-1] < s[2:])) + 1
    return (float(f[mins[0]]) if mins.size else None), sv


def main(argv: list[str] | None = None) -> dict:
    args = study_args(__doc__, argv, quick_help="same run (this study is fast)")

    f = np.linspace(0.01, 200.0, 40_000)  # fine grid: 5 mHz, for the anti-resonance
    res: dict = {
        "table1": TABLE1.tolist(),
        "rounding_tolerance": ROUNDING,
        "reduced_dofs_0based": REDUCED,
        "seed_limiting_frequency_hz": SEED_LIMITING_HZ,
        "limiting_frequency_grid_hz": [float(f[0]), float(f[-1]), int(f.size)],
        "candidates": {},
    }
    svs = {}
    for name, (k, m, zeta) in CANDIDATES.items():
        M, K = bd.chain([m] * 4, [k] * 4, grounded=(True, False))
        C_pkg = bd.modal_damping(M, K, zeta)
        C_cf, fn_cf = closed_form_C(k, m, zeta)
        system = bd.System(M, K, C_pkg)
        fd, zd = system.modes()
        f_lim, sv = limiting_frequency(system, f)
        svs[name] = sv
        res["candidates"][name] = {
            "k": k,
            "m": m,
            "zeta": zeta,
            "zeta_sqrt_km": zeta * np.sqrt(k * m),
            "C": C_pkg.tolist(),
            "closed_form_vs_package_max_abs": float(np.abs(C_cf - C_pkg).max()),
            "max_abs_dev_from_table1": float(np.abs(C_pkg - TABLE1).max()),
            "reproduces_table1_to_rounding": bool(np.all(np.abs(C_pkg - TABLE1) <= ROUNDING + 1e-12)),
            "ratio_to_table1_fit": float(np.sum(C_pkg * TABLE1) / np.sum(TABLE1 * TABLE1)),
            "natural_frequencies_hz": fn_cf.tolist(),
            "damped_frequencies_hz": fd.tolist(),
            "modal_damping_ratios": zd.tolist(),
            "limiting_frequency_hz": f_lim,
            # dofs 2 and 4 held fixed leave masses 1 and 3 each between two springs k:
            # det H_sub = 0 (undamped) at sqrt(2k/m), a double anti-resonance.
            "limiting_frequency_closed_form_hz": float(np.sqrt(2 * k / m) / (2 * np.pi)),
            "first_mode_in_0_25_hz": bool(fn_cf[0] < 25.0),
        }

    # Table 1 determines only the product zeta*sqrt(k*m): C = zeta*sqrt(k*m) * C_unit.
    C_unit, _ = closed_form_C(1.0, 1.0, 1.0)
    s_hat = float(np.sum(C_unit * TABLE1) / np.sum(C_unit * C_unit))
    s_grid = np.linspace(5.0, 10.0, 500_001)
    ok = np.all(np.abs(s_grid[:, None, None] * C_unit - TABLE1) <= ROUNDING, axis=(1, 2))
    res["table1_scale"] = {
        "what": "Table 1 = s * C_unit with s = zeta*sqrt(k*m) (N s/m); C_unit from k=m=zeta=1",
        "least_squares_s": s_hat,
        "s_interval_reproducing_table1_to_rounding": [
            round(float(s_grid[ok].min()), 4),
            round(float(s_grid[ok].max()), 4),
        ]
        if ok.any()
        else None,
        "s_stated": 0.02 * np.sqrt(2e5),
        "s_km_1e5": 0.02 * np.sqrt(1e5),
        "stated_over_table1": float(0.02 * np.sqrt(2e5) / s_hat),
    }
    pref = res["candidates"][PREFERRED]
    seed_sys = bd.seed_4dof()
    res["package_seed_4dof_matches_preferred"] = bool(
        np.allclose(seed_sys.C, pref["C"], rtol=0, atol=1e-12)
    )
    lims = {n: c["limiting_frequency_hz"] for n, c in res["candidates"].items()}
    res["conclusion"] = (
        f"The stated k=2e5 N/m, m=1 kg, zeta=2% gives sqrt(2) x Table 1 (ratio "
        f"{res['candidates'][list(CANDIDATES)[0]]['ratio_to_table1_fit']:.4f}). Table 1 fixes only "
        f"zeta*sqrt(k*m) = {s_hat:.3f} N s/m (least squares; rounding allows "
        f"{res['table1_scale']['s_interval_reproducing_table1_to_rounding']}), so k*m=1e5 at 2% and "
        f"zeta=2%/sqrt2 at k=2e5 reproduce it equally. The reduced-model limiting frequency "
        f"separates them: "
        + ", ".join(f"{n}: {v:.1f} Hz" for n, v in lims.items())
        + f"; the seed says ~{SEED_LIMITING_HZ:.0f} Hz, which only k=1e5, m=1 (zeta=2%) matches. "
        "(Analytically the reduced model's anti-resonance is sqrt(2k/m)/2pi: masses 1 and 3 "
        "with dofs 2, 4 held. Under the stated k=2e5 the 2nd natural frequency is also 71.2 Hz, "
        "but that is a resonance peak, not the anti-resonance the seed reads.) "
        "k=1e5, m=1 is also the k, m of the seed's own 6-dof example, and keeps the stated 2% damping. "
        "Preferred: k=1e5 N/m, m=1 kg, zeta=2% (bayesdsm.seed_4dof default)."
    )
    res["convention"] = (
        "C = M Phi diag(2 zeta Omega) Phi^T M, mass-normalised undamped modes; "
        "reduced model = 2x2 sub-matrix of the full H (0-based dofs 1, 3)"
    )

    write_json(args.out / "table1.json", res)
    _plots(args.out, f, svs, res)
    print(res["conclusion"])
    return res


def _plots(out: Path, f: np.ndarray, svs: dict, res: dict) -> None:
    fig = Figure(figsize=(11.0, 4.4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    matrix_plot(np.array(res["candidates"][PREFERRED]["C"]), ref=TABLE1, ax=ax1)
    ax1.set_title("C for k=1e5 N/m, m=1 kg, ζ=2 % (Table 1 in parentheses), N s/m", fontsize=9)
    matrix_plot(np.array(res["candidates"][list(CANDIDATES)[0]]["C"]), ref=np.sqrt(2) * TABLE1, ax=ax2)
    ax2.set_title("C for the stated k=2e5 N/m, m=1 kg, ζ=2 % (√2 × Table 1 in parentheses)", fontsize=9)
    fig.savefig(out / "table1_C.png", dpi=110)

    fig = Figure(figsize=(11.0, 4.0), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, name in zip(axes, [PREFERRED, list(CANDIDATES)[0]], strict=True):
        singular_value_plot(f, svs[name], ax=ax)
        lim = res["candidates"][name]["limiting_frequency_hz"]
        ax.axvline(SEED_LIMITING_HZ, color="0.4", ls=":", lw=1, label="seed: ~70 Hz")
        ax.axvline(lim, color="r", ls="--", lw=1, label=f"lowest anti-resonance {lim:.1f} Hz")
        ax.set_title(f"reduced 2-dof FRF (dofs 2, 4), {name}", fontsize=9)
        ax.legend(fontsize=7)
    fig.savefig(out / "table1_limiting_frequency.png", dpi=110)


if __name__ == "__main__":
    main()
