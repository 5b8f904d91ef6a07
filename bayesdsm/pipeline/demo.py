"""The built-in demo: the seed's 4-dof chain, a simulated test, DSM and posterior of C.

:func:`acquired_data` simulates a MIMO random test of the chain in the time domain
(:func:`bayesdsm.testsim.acquire`: 8× faster than the DAQ rate, decimated by a
zero-phase anti-alias filter on force and response, sensor noise on the accelerations)
and estimates H1; :func:`demo_data` is the idealised alternative (``--iid``): the exact
FRF plus independent complex noise of std ``r·|H|``. Either gives the data and the
deterministic DSM result; :func:`run_demo` adds the posterior, writes the plots, the
posterior netCDF and ``demo.json``, and returns the summary that ``bayesdsm demo``
prints.
"""

from __future__ import annotations

import inspect
import json
from pathlib import Path

import numpy as np

from ..dsm import dsm
from ..noise import add_noise, noise_std
from ..posterior import Identification, identify
from ..systems import seed_4dof
from ..testsim.acquire import acquire

__all__ = ["DEMO_FREQS", "DEMO_TEST", "demo_data", "acquired_data", "run_demo"]

#: Frequency grid of the demo: 240 lines, 0.5–120 Hz (all four modes).
DEMO_FREQS = (0.5, 120.0, 240)


#: The demo's test: four uncorrelated random forces (0–200 Hz), accelerations, Hann,
#: 0.25 Hz lines, 31 averages at 50 % overlap (68 s of data); every 2nd line of 2–120 Hz.
DEMO_TEST = {
    "test": "random",
    "fs": 512.0,
    "oversample": 8,
    "nperseg": 2048,
    "n_averages": 31,
    "overlap": 0.5,
    "band": (0.0, 200.0),
    "lines_hz": (2.0, 120.0),
    "line_step": 2,
}


def acquired_data(noise: float, seed: int) -> dict[str, object]:
    """The demo's simulated random test of the seed 4-dof chain, its H1 and DSM result.

    Parameters
    ----------
    noise : float
        Sensor noise on each acceleration channel: white, std ``noise`` × the channel's
        RMS (``acquire``'s ``output_noise``).
    seed : int
        The test uses the first child of ``SeedSequence(seed)``; :func:`run_demo`
        gives the second to the sampler.

    Returns
    -------
    dict
        ``system``, ``freqs`` (Hz, the 237 analysis lines), ``H_true`` (``System.frf``)
        and ``H`` (the H1 estimate converted to receptance), (237, 4, 4);
        ``estimate`` (the :class:`~bayesdsm.testsim.FRFEstimate` on those lines),
        ``result`` (:class:`~bayesdsm.DSMResult`), ``data`` (a sentence saying how the
        data were made).
    """
    system = seed_4dof()
    child = np.random.SeedSequence(seed).spawn(2)[0]
    opts = {k: x for k, x in DEMO_TEST.items() if k not in ("lines_hz", "line_step")}
    est = acquire(system, output_noise=noise, seed=np.random.default_rng(child), **opts)
    lo, hi = DEMO_TEST["lines_hz"]
    sel = np.flatnonzero((est.freqs >= lo) & (est.freqs <= hi))[:: DEMO_TEST["line_step"]]
    f = est.freqs[sel]
    H = est.H[sel] / ((2j * np.pi * f) ** 2)[:, None, None]
    sub = est.select(sel)
    data = (
        "MIMO random test simulated in the time domain (4 uncorrelated forces 0-200 Hz, "
        f"512 Hz x 8, zero-phase FIR anti-alias filter, decimated), accelerations with "
        f"{noise:g} x RMS sensor noise, H1 with Hann, {est.n_averages} averages at 50 % "
        f"overlap; {f.size} lines {f[0]:g}-{f[-1]:g} Hz"
    )
    return {
        "system": system,
        "freqs": f,
        "H_true": system.frf(f),
        "H": H,
        "estimate": sub,
        "result": dsm(H, f),
        "data": data,
    }


def demo_data(noise: float, seed: int) -> dict[str, object]:
    """The demo's system, grid, noisy FRF and DSM result (no sampling or files).

    Parameters
    ----------
    noise : float
        Relative noise level ``r``: complex Gaussian noise of standard deviation
        ``r·|H|`` per line and element.
    seed : int
        The noise uses the first child of ``SeedSequence(seed)``; :func:`run_demo`
        gives the second to the sampler.

    Returns
    -------
    dict
        ``system`` (:class:`~bayesdsm.System`), ``freqs`` (Hz, (240,)), ``H_true`` and
        ``H`` (receptance, (240, 4, 4)), ``result`` (:class:`~bayesdsm.DSMResult`).
    """
    system = seed_4dof()
    f = np.linspace(*DEMO_FREQS)
    H_true = system.frf(f)
    child = np.random.SeedSequence(seed).spawn(2)[0]
    H = add_noise(H_true, noise_std(H_true, noise), seed=np.random.default_rng(child))
    data = (
        f"exact FRF plus complex Gaussian noise of std {noise:g} |H| per line and element; "
        f"{f.size} lines {f[0]:g}-{f[-1]:g} Hz"
    )
    return {"system": system, "freqs": f, "H_true": H_true, "H": H, "result": dsm(H, f), "data": data}


def _takes_estimate() -> bool:
    """Whether ``identify`` takes an FRFEstimate (its ``freqs`` has a default)."""
    return inspect.signature(identify).parameters["freqs"].default is None


def run_demo(
    out: Path, *, noise: float = 1e-3, seed: int = 0, iid: bool = False, progress: bool = False
) -> tuple[dict, Identification]:
    """Identify C of the demo by DSM and by the posterior; write plots and JSON to ``out``.

    Parameters
    ----------
    out : Path
        Output directory (made if missing): ``demo_frf.png``, ``demo_L.png``,
        ``demo_forest.png``, ``demo_C.png``, ``demo_singular_values.png``,
        ``demo_posterior.nc`` and ``demo.json``.
    noise, seed : float, int
        As in :func:`acquired_data` (or :func:`demo_data` with ``iid``); the noise level is
        treated as unknown by the posterior.
    iid : bool
        Use the idealised data of :func:`demo_data` instead of the simulated test.
    progress : bool
        Show the sampler's progress bar.

    Returns
    -------
    summary : dict
        What ``demo.json`` holds (JSON types).
    posterior : Identification
    """
    d = demo_data(noise, seed) if iid else acquired_data(noise, seed)
    system, f, result = d["system"], d["freqs"], d["result"]
    sampler_seed = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
    if not iid and _takes_estimate():
        source = "the FRFEstimate (H1 with its coherence and averages)"
        post = identify(d["estimate"], seed=sampler_seed, progress=progress)
    else:
        source = "H alone, noise=None" + ("" if iid else " (this identify does not take an FRFEstimate)")
        post = identify(d["H"], f, seed=sampler_seed, progress=progress)
    C_true, C_dsm = system.C, result.C
    C_mean = post.mean("C")
    lo, hi = post.interval("C", 0.9)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = _plots(out, d, post, C_mean, lo, hi)
    post.to_netcdf(out / "demo_posterior.nc")

    def rel(C: np.ndarray) -> float:
        return float(np.linalg.norm(C - C_true) / np.linalg.norm(C_true))

    iu = np.triu_indices(system.n)
    reading = (
        "complex Gaussian, std r|H| per line and element"
        if iid
        else "white sensor noise on each acceleration channel, std r x its RMS"
    )
    summary = {
        "system": system.name,
        "path": "iid" if iid else "test",
        "data": d["data"],
        "identified_from": source,
        "freqs_hz": [float(f[0]), float(f[-1]), int(f.size)],
        "noise": {"reading": reading, "r": noise, "seed": seed, "treated_as": "unknown"},
        "C_true": C_true.tolist(),
        "C_dsm": C_dsm.tolist(),
        "C_posterior_mean": C_mean.tolist(),
        "C_interval_90": [lo.tolist(), hi.tolist()],
        "relative_error_C": {"dsm": rel(C_dsm), "posterior_mean": rel(C_mean)},
        "max_abs_error_C": {
            "dsm": float(np.abs(C_dsm - C_true).max()),
            "posterior_mean": float(np.abs(C_mean - C_true).max()),
        },
        "covered_90": [int(((lo <= C_true) & (C_true <= hi))[iu].sum()), int(iu[0].size)],
        "adequate": bool(post.adequate),
        "converged": post.converged,
        "rhat_max": post.rhat_max,
        "ess_min": post.ess_min,
        "files": files | {"posterior": "demo_posterior.nc"},
    }
    (out / "demo.json").write_text(json.dumps(summary, indent=2))
    return summary, post


def _plots(out: Path, d: dict, post: Identification, C_mean, lo, hi) -> dict[str, str]:
    """The demo's five PNGs; returns their names by role."""
    from matplotlib.figure import Figure

    from ..plotting import forest_plot, matrix_plot, singular_value_plot, spatial_plot

    system, f, result = d["system"], d["freqs"], d["result"]
    files = {}

    def save(fig: Figure, key: str, name: str) -> None:
        fig.savefig(out / name, dpi=110)
        files[key] = name

    fig = Figure(figsize=(10, 7.5), layout="constrained")
    spatial_plot(
        f,
        d["H"],
        ref=d["H_true"],
        fig=fig,
        labels=("measured", "truth"),
        title="|H| (m/N): measured FRF vs truth",
    )
    save(fig, "frf", "demo_frf.png")
    w = 2 * np.pi * f
    true_L = system.L(f)
    L_draws = w[None, :, None, None] * post.draws("C")[:, None]
    band = tuple(np.quantile(L_draws, [0.05, 0.95], axis=0))
    half = (band[1] - band[0]) / 2 / np.maximum(np.abs(true_L), 1e-300)
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    spatial_plot(
        f,
        result.L,
        part="real",
        ref=true_L,
        band=band,
        fig=fig,
        labels=("Imag H⁻¹ (noisy)", "ωC true"),
        title="L(ω) (N/m): Imag H⁻¹ of the noisy H, truth, posterior 90 % band of ωC "
        f"(median half-width {np.median(half):.1e} of |ωC|; y clipped to truth)",
    )
    for ax, Lij in zip(fig.axes, true_L.reshape(f.size, -1).T, strict=False):
        pad = 0.25 * (Lij.max() - Lij.min()) + 1e-12
        ax.set_ylim(Lij.min() - pad, Lij.max() + pad)
    save(fig, "L", "demo_L.png")
    fig = Figure(figsize=(6.0, 4.6), layout="constrained")
    ax = forest_plot(C_mean, lo, hi, truth=system.C, other=result.C, ax=fig.subplots())
    ax.set_title("C: posterior mean and 90 % interval vs DSM regression", fontsize=9)
    save(fig, "forest", "demo_forest.png")
    fig = Figure(figsize=(6.2, 4.6), layout="constrained")
    ax = matrix_plot(C_mean, ref=system.C, ax=fig.subplots())
    ax.set_title("C posterior mean (true in parentheses), N s/m", fontsize=9)
    save(fig, "C", "demo_C.png")
    fig = Figure(figsize=(6.2, 4.0), layout="constrained")
    ax = singular_value_plot(f, np.linalg.svd(d["H"], compute_uv=False), ax=fig.subplots())
    ax.set_title("singular values of the noisy H (m/N)", fontsize=9)
    save(fig, "sv", "demo_singular_values.png")
    return files
