"""Noise models of a measured FRF matrix and the Monte Carlo driver of the DSM pipeline.

Noise model: complex circular Gaussian, independent on every line ``k`` and element
``(i, j)``, added to ``H`` in the units of its ``kind``::

    H_noisy[k, i, j] = H[k, i, j] + σ[k, i, j] · (x + j y) / √2,   x, y ~ N(0, 1),

so that ``E|H_noisy − H|² = σ²``: ``σ`` is the *complex* standard deviation, and the
real and imaginary parts each have standard deviation ``σ/√2``.

The seed paper (Ozgen & Kim) adds noise of "0.01 %, 0.1 % and 1 % of the dynamic range
of the signal" without saying more; :func:`noise_std` offers the readings:

``"line"``
    ``σ = level · |H_ij(ω_k)|``: relative to each element on each line (the contract's
    float ``noise``; a constant signal-to-noise ratio on every line).
``"range"``
    ``σ = level · max_k |H_ij(ω_k)|``: relative to each element's peak over the band
    ("% of the dynamic range of the signal", each FRF a signal), constant over
    frequency, so the lines away from resonance have a far worse signal-to-noise ratio.
``"global"``
    ``σ = level · max_{k,i,j} |H_ij(ω_k)|``: one σ for the whole measurement, relative
    to the largest magnitude of any element on any line (the range of one acquisition
    system shared by all 16 FRFs).
``"absolute"``
    ``σ = level`` in the units of ``H``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import _validate as v
from ._executor import as_executor, run_tasks
from ._linalg import inv
from ._prepare import damping_count, prepare
from .model.damping import get as get_damping
from .types import DAMPING_MODELS, MonteCarloResult, basis

__all__ = ["READINGS", "noise_std", "add_noise", "monte_carlo"]

#: Readings of a noise level, see the module docstring.
READINGS = ("line", "range", "global", "absolute")

#: Realisations per random stream. Realisation ``i`` draws from stream ``i // _GROUP``,
#: so its noise depends only on the seed and ``i``: not on the chunking, the number of
#: threads or ``n_real``. A fixed constant: changing it changes every result.
_GROUP = 32
#: Target number of complex matrix elements per worker chunk (at least one group). 2¹⁷
#: (2 MB of complex128) keeps a chunk's arrays in L2 cache and was measured fastest
#: (``benchmarks/bench_montecarlo.py --sweep``). Results do not depend on it.
_CHUNK_ELEMENTS = 2**17
#: Complex matrix elements per task sent to an ``executor`` (about a second of work
#: here). Fixed, so the tasks, like the random streams, do not depend on the number of
#: workers; results depend on neither.
_TASK_ELEMENTS = 2**22
#: Memory (bytes) spent on the stored L(ω) realisations behind ``L_quantiles``.
_QUANTILE_BYTES = 2**27
_QUANTILE_MIN = 64
_QUANTILE_MAX = 1000

Perturb = Callable[[np.ndarray, np.random.Generator], np.ndarray]


def noise_std(H: np.ndarray, level: float | np.ndarray, *, reading: str = "line") -> np.ndarray:
    """Complex standard deviation of the noise on every element and line of ``H``.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n_out, n_in), complex
        The noise-free FRF matrix (any ``kind``: the noise is in its units).
    level : float, or ndarray broadcastable to ``H`` for ``reading="absolute"``
        Noise level, >= 0: a fraction (``0.001`` is 0.1 %) for the relative readings,
        or a standard deviation in the units of ``H`` for ``"absolute"``.
    reading : {"line", "range", "global", "absolute"}
        ``"line"``: ``level·|H_ij(ω)|``; ``"range"``: ``level·max_ω |H_ij(ω)|`` per
        element; ``"global"``: ``level·max_{ω,i,j} |H_ij(ω)|``; ``"absolute"``:
        ``level``. See the module docstring.

    Returns
    -------
    ndarray, shape (n_freq, n_out, n_in), float
        ``σ``: the complex standard deviation; real and imaginary parts each ``σ/√2``.
    """
    Hm = v.frf(H, square=False)
    v.choice("reading", reading, READINGS)
    lev = v.level(level, Hm.shape, absolute=reading == "absolute")
    if reading == "line":
        return lev * np.abs(Hm)
    if reading == "range":
        return np.broadcast_to(lev * np.abs(Hm).max(axis=0), Hm.shape).copy()
    if reading == "global":
        return np.full(Hm.shape, lev * np.abs(Hm).max())
    return np.broadcast_to(lev, Hm.shape).copy()


def add_noise(
    H: np.ndarray, std: float | np.ndarray, *, seed: object = None, size: int | None = None
) -> np.ndarray:
    """``H`` plus complex circular Gaussian noise of complex standard deviation ``std``.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n_out, n_in), complex
        Noise-free FRF matrix.
    std : float or ndarray broadcastable to ``H``
        Complex standard deviation ``σ`` >= 0 (e.g. from :func:`noise_std`): real and
        imaginary parts of the noise each have standard deviation ``σ/√2``.
    seed : int or numpy.random.Generator, optional
        Source of randomness; the same seed gives bit-identical output.
    size : int, optional
        Number of independent realisations.

    Returns
    -------
    ndarray, complex
        Shape of ``H`` if ``size`` is None, else ``(size, n_freq, n_out, n_in)``.
    """
    Hm = v.frf(H, square=False)
    sd = v.std_array(std, Hm.shape)
    gen = v.rng(seed)
    m = 1 if size is None else v.positive_int(size, "size")
    out = np.empty((m, *Hm.shape), dtype=np.complex128)
    _noisy(Hm, sd / np.sqrt(2.0), gen, out)
    return out[0] if size is None else out


def monte_carlo(
    H: np.ndarray,
    freqs: np.ndarray,
    *,
    level: float | np.ndarray,
    reading: str = "line",
    n_real: int = 1000,
    seed: object = None,
    kind: str = "receptance",
    damping: str = "viscous",
    order: int | None = None,
    perturb: Perturb | None = None,
    workers: int | None = None,
    executor: object = None,
) -> MonteCarloResult:
    """Distribution of the DSM identification (:func:`bayesdsm.dsm`) under FRF noise.

    Each realisation ``r`` is ``H_r = perturb(H) + noise`` (noise as in
    :func:`noise_std` with ``level`` and ``reading``, computed from the given ``H``),
    then the seed's pipeline: ``S = H_r⁻¹`` (Eq. 2, after conversion to receptance),
    ``L = Imag S`` (Eq. 3), the regressions of Eqs. 4 and 14. All realisations are
    processed as stacked arrays in memory-bounded chunks (no loop over realisations).

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Noise-free FRF matrix in the units of ``kind``.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz, strictly increasing, > 0.
    level, reading
        The noise model: see :func:`noise_std`. The noise is added in the units of
        ``kind`` (for ``"range"`` and ``"global"`` the peak is that of the
        ``kind``'s FRF).
    n_real : int
        Number of realisations.
    seed : int or numpy.random.Generator, optional
        Same seed → bit-identical result, independent of ``workers`` and of the
        chunking; the first ``m`` realisations are the same for every ``n_real >= m``.
    kind, damping, order
        As in :func:`bayesdsm.dsm`.
    perturb : callable, optional
        ``perturb(H_batch, rng) -> H_batch``: a systematic error applied before the
        noise, ``H_batch`` of shape ``(m, n_freq, n, n)`` (copies of ``H``, ``kind``
        units), ``rng`` a ``numpy.random.Generator``. It is called on consecutive groups
        of at most 32 realisations, each with its own generator, possibly from several
        threads at once: it must be a pure function of its arguments.
    workers : int, optional
        Threads over chunks (default: ``min(2, os.cpu_count())``). NumPy's random
        generators and batched inverse release the GIL, so threads speed it up.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Run the realisations there instead, in tasks of a fixed size (about 4·10⁶
        complex matrix elements: ``⌈n_real · n_freq · n² / 2²²⌉`` tasks, rounded to
        groups of 32 realisations). The result is bit-identical to the serial run. For a
        process pool or a Dask cluster, ``perturb`` must pickle (a module-level
        function). Not together with ``workers``.

    Returns
    -------
    MonteCarloResult
        Per-realisation matrices (``C``, ``D``, ``coef``, ``K``, ``M``: leading axis
        ``n_real``), mean and standard deviation of ``L(ω)`` over all realisations, and
        its 5/50/95 % quantiles from the first ``n_quantile`` realisations (at most 1000
        and at most 128 MB of stored L).

    Notes
    -----
    Memory: the per-realisation matrices, per-group (32 realisations) mean and spread of
    L (2 × n_real/32 × n_freq × n² floats), the stored L of the quantiles, and per
    worker a few chunk buffers of max(2¹⁷, 32·n_freq·n²) complex values. Cost: one
    LAPACK inverse per line and realisation (about 1 µs for 4 × 4 here) plus 2 n²
    normals per line and realisation.

    Raises
    ------
    ValueError, TypeError
        For malformed input (before any work), or a ``perturb`` returning an array of
        the wrong shape, dtype or with non-finite values.
    """
    v.choice("damping", damping, DAMPING_MODELS)
    p = v.order(order, damping == "poly")
    m = prepare(H, freqs, kind=kind, n_damping=damping_count(damping, p))
    Hm, f = m.H, m.freqs
    v.choice("reading", reading, READINGS)
    n_real = v.positive_int(n_real, "n_real")
    if perturb is not None and not callable(perturb):
        raise TypeError(f"perturb must be a callable (H_batch, rng) -> H_batch; received {perturb!r}")
    n_workers = v.positive_int(min(2, os.cpu_count() or 1) if workers is None else workers, "workers")
    pool = as_executor(executor)
    if pool is not None and workers is not None:
        raise ValueError(f"workers must be None when an executor is given; received {workers!r}")
    sd = noise_std(Hm, level, reading=reading)
    root = np.random.SeedSequence(v.rng(seed).integers(0, 2**63, size=4).tolist())

    plan = _Plan(Hm, f, kind, damping, p, sd, n_real, perturb, root)
    step = plan.work.groups_per_chunk if pool is None else plan.groups_per_task
    tasks = [(plan.work, g0, plan.streams[g0 : g0 + step]) for g0 in range(0, plan.n_groups, step)]
    if pool is None and n_workers > 1 and len(tasks) > 1:
        with ThreadPoolExecutor(max_workers=n_workers) as threads:
            run_tasks(_chunk, tasks, threads, sink=plan.store)
    else:
        run_tasks(_chunk, tasks, pool, sink=plan.store)
    return plan.result(level, reading)


class _Work:
    """What every chunk needs (small: it travels to the workers), and the chunk's work."""

    def __init__(self, H, f, kind, damping, order, sd, n_real, perturb) -> None:
        self.H, self.n_real, self.perturb = H, n_real, perturb
        n_freq, n, _ = H.shape
        w = v.omega(f)
        # Noise is added in kind units: (H + σ z/√2)/(jω)^p = H_r + z·σ/(√2 (jω)^p).
        p = v.KIND_POWER[kind]
        self.conv = (1j * w) ** p
        self.Hr = H / self.conv[:, None, None]
        self.scale = sd / np.sqrt(2.0) if p == 0 else sd / np.sqrt(2.0) / self.conv[:, None, None]
        self.L0 = inv(self.Hr).imag.reshape(-1)
        # Eqs. 4 and 14 as one projection of S's interleaved (real, imag) columns: the rows
        # of the L(ω) regression of fit_arrays, then those of (K, M).
        self.n_coef = basis(w, damping, order).shape[1]
        self.proj = np.vstack(
            [
                _projection(basis(w, damping, order)),
                _projection(np.stack([np.ones_like(w), -(w**2)], axis=1)),
            ]
        )
        self.per_real = n_freq * n * n
        self.groups_per_chunk = max(1, _CHUNK_ELEMENTS // (self.per_real * _GROUP))
        self.n_quantile = min(
            n_real, _QUANTILE_MAX, max(_QUANTILE_MIN, _QUANTILE_BYTES // (8 * self.per_real))
        )

    def rows(self, g0: int, g1: int) -> tuple[int, int]:
        """Realisations ``r0:r1`` of groups ``g0:g1``."""
        return g0 * _GROUP, min(g1 * _GROUP, self.n_real)

    def chunk(self, g0: int, streams: list) -> dict:
        """Noise, inversion and regressions for groups ``g0 … g0 + len(streams)``.

        Every number is computed per realisation or per group of ``_GROUP``, so the
        result does not depend on how the groups are cut into chunks.
        """
        g1 = g0 + len(streams)
        r0, r1 = self.rows(g0, g1)
        m, (n_freq, n, _) = r1 - r0, self.H.shape
        Hn = np.empty((m, n_freq, n, n), dtype=np.complex128)
        for g, ss in zip(range(g0, g1), streams, strict=True):  # one stream per group
            a, b = self.rows(g, g + 1)
            noise_ss, perturb_ss = ss.spawn(2)
            base = self.Hr if self.perturb is None else self._perturbed(b - a, perturb_ss)
            _noisy(base, self.scale, np.random.Generator(np.random.PCG64(noise_ss)), Hn[a - r0 : b - r0])
        S = inv(Hn)
        del Hn
        R = np.matmul(self.proj, S.view(np.float64).reshape(m, n_freq, 2 * n * n))
        L = S.imag.reshape(m, -1)
        q1 = min(r1, self.n_quantile)
        part = {
            "B": R[:, : self.n_coef, 1::2].reshape(m, self.n_coef, n, n),
            "KM": R[:, self.n_coef :, 0::2].reshape(m, 2, n, n),
            "L_keep": L[: max(q1 - r0, 0)].T.copy(),
        }
        d = L - self.L0  # shifted by the noise-free L: no cancellation in the variance
        del S, L
        mean_g = np.empty((g1 - g0, self.per_real))
        m2_g = np.empty((g1 - g0, self.per_real))
        for g in range(g0, g1):  # per group, so that the numbers do not depend on chunking
            a, b = self.rows(g, g + 1)
            dg = d[a - r0 : b - r0]
            s1 = dg.sum(axis=0)
            mean_g[g - g0] = self.L0 + s1 / (b - a)
            m2_g[g - g0] = np.einsum("rk,rk->k", dg, dg) - s1 * s1 / (b - a)
        return part | {"g0": g0, "g1": g1, "L_mean_g": mean_g, "L_m2_g": m2_g}

    def _perturbed(self, m: int, ss: np.random.SeedSequence) -> np.ndarray:
        batch = np.broadcast_to(self.H, (m, *self.H.shape)).copy()
        got = self.perturb(batch, np.random.Generator(np.random.PCG64(ss)))
        if not isinstance(got, np.ndarray) or got.shape != batch.shape:
            shape = getattr(got, "shape", type(got).__name__)
            raise ValueError(f"perturb must return an array of shape {batch.shape}; received {shape}")
        if not np.iscomplexobj(got) or not np.all(np.isfinite(got)):
            raise ValueError("perturb must return a finite complex array")
        return got / self.conv[:, None, None]


def _chunk(work: _Work, g0: int, streams: list) -> dict:
    """Module-level task (it pickles): :meth:`_Work.chunk` in memory-bounded pieces."""
    step = work.groups_per_chunk
    parts = [work.chunk(g, streams[g - g0 : g - g0 + step]) for g in range(g0, g0 + len(streams), step)]
    if len(parts) == 1:
        return parts[0]
    out = {k: np.concatenate([p[k] for p in parts]) for k in ("B", "KM", "L_mean_g", "L_m2_g")}
    out["L_keep"] = np.concatenate([p["L_keep"] for p in parts], axis=1)
    return out | {"g0": g0, "g1": parts[-1]["g1"]}


class _Plan:
    """Preallocated outputs of one Monte Carlo run, filled chunk by chunk."""

    def __init__(self, H, f, kind, damping, order, sd, n_real, perturb, root) -> None:
        self.work = _Work(H, f, kind, damping, order, sd, n_real, perturb)
        self.H, self.f, self.kind, self.damping = H, f, kind, damping
        self.n_real, self.perturb, self.sd = n_real, perturb, sd
        n = H.shape[-1]
        per_real, self.n_quantile = self.work.per_real, self.work.n_quantile
        self.n_groups = -(-n_real // _GROUP)
        self.groups_per_task = max(1, _TASK_ELEMENTS // (per_real * _GROUP))
        self.streams = root.spawn(self.n_groups)
        self.L_keep = np.empty((per_real, self.n_quantile))
        self.L_mean_g = np.empty((self.n_groups, per_real))
        self.L_m2_g = np.empty((self.n_groups, per_real))
        self.B = np.empty((n_real, self.work.n_coef, n, n))
        self.KM = np.empty((n_real, 2, n, n))

    def store(self, _index: int, part: dict) -> None:
        """Copy one chunk's numbers into the outputs (chunks own disjoint rows)."""
        g0, g1 = part["g0"], part["g1"]
        r0, r1 = self.work.rows(g0, g1)
        self.B[r0:r1] = part["B"]
        self.KM[r0:r1] = part["KM"]
        q = part["L_keep"].shape[1]
        self.L_keep[:, r0 : r0 + q] = part["L_keep"]
        self.L_mean_g[g0:g1] = part["L_mean_g"]
        self.L_m2_g[g0:g1] = part["L_m2_g"]

    def result(self, level: object, reading: str) -> MonteCarloResult:
        counts = np.full(self.n_groups, float(_GROUP))
        counts[-1] = self.n_real - _GROUP * (self.n_groups - 1)
        L_mean = counts @ self.L_mean_g / self.n_real
        m2 = np.sum(self.L_m2_g, axis=0) + counts @ (self.L_mean_g - L_mean) ** 2
        L_std = np.sqrt(np.clip(m2, 0.0, None) / max(self.n_real - 1, 1))
        L_q = np.quantile(self.L_keep, [0.05, 0.5, 0.95], axis=1)
        shape = self.H.shape
        mats: dict[str, np.ndarray | None] = {"C": None, "D": None, "coef": None}
        mats.update(get_damping(self.damping).from_coefficients(self.B))
        lev = f"{float(level):g}" if np.ndim(level) == 0 else "array"
        desc = (
            f"complex circular Gaussian, reading={reading!r}, level={lev}, added in "
            f"{self.kind} units; real and imaginary parts each std/sqrt(2)"
        )
        if self.perturb is not None:
            desc += f"; after perturb={getattr(self.perturb, '__name__', repr(self.perturb))}"
        return MonteCarloResult(
            **mats,
            K=self.KM[:, 0],
            M=self.KM[:, 1],
            L_mean=L_mean.reshape(shape),
            L_std=L_std.reshape(shape),
            L_quantiles=L_q.reshape(3, *shape),
            freqs=self.f,
            damping=self.damping,
            noise=desc,
            reading=reading,
            noise_std=self.sd,
            n_quantile=self.n_quantile,
        )


def _projection(X: np.ndarray) -> np.ndarray:
    """Least-squares projection ``P`` (P, n_freq) with ``B = P Y`` for ``Y ≈ X B``.

    The same column-scaled pseudo-inverse as :func:`bayesdsm._linalg.lstsq_basis` (used
    by :func:`bayesdsm.dsm`), computed once per run instead of once per chunk.
    """
    scale = np.sqrt(np.sum(X**2, axis=0))
    scale = np.where(scale > 0, scale, 1.0)
    return np.linalg.pinv(X / scale) / scale[:, None]


def _noisy(H: np.ndarray, scale: np.ndarray, gen: np.random.Generator, out: np.ndarray) -> None:
    """Fill ``out`` (m, *H.shape) with ``H + scale·(x + j y)``, x, y standard normal."""
    buf = out.view(np.float64).reshape(*out.shape, 2)
    gen.standard_normal(out=buf)
    if np.iscomplexobj(scale):
        out *= scale
    else:
        buf *= scale[..., None]
    out += H
