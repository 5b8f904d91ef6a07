"""Which measured dofs to keep for DSM damping identification.

The seed's advice (Sec. 2.2.3): fewer dofs keep the weakest singular values of ``H``
out of the noise, but too few make the model incomplete below the band of interest.
:func:`advise_dofs` scores subsets of the measured dofs by the predicted error of the
identified viscous ``C``, the limiting frequency of the reduced model and its spatial
coverage, from the measured ``H`` and its noise alone.
"""

from __future__ import annotations

import itertools
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import _validate as v
from ._prepare import min_lines, prepare
from .diagnostics import describe_noise, floor_from_var, limiting_frequency, receptance_noise
from .propagation import dsm_var_total

__all__ = ["Advice", "Candidate", "advise_dofs", "MAX_EXHAUSTIVE"]

#: Sizes with at most this many subsets are searched exhaustively; larger ones by a
#: greedy forward selection followed by Fedorov-type single exchanges.
MAX_EXHAUSTIVE = 5000
#: Complex elements per batch of subsets (memory bound of the vectorised evaluation).
_CHUNK = 2_000_000
#: Threads over chunks of subsets (at most the number of CPUs); results do not depend on it.
_WORKERS = 2
#: Exchange search: at most this many improving exchanges per start, and forward starts
#: from this many of the best single dofs (plus one backward start from all dofs).
_MAX_EXCHANGES = 100
_STARTS = 8


@dataclass(frozen=True)
class Candidate:
    """One subset of dofs scored by :func:`advise_dofs`.

    Attributes
    ----------
    dofs : tuple of int
        The kept dofs (0-based indices of ``H``), ascending.
    predicted_error : float
        Predicted relative Frobenius (RMS) error ``√E‖δC‖²_F / ‖C‖_F`` of the viscous C
        identified from this sub-matrix over the band (``inf`` if singular there).
    limiting_frequency : float or None
        Lowest anti-resonance (Hz) of the sub-matrix's smallest singular value:
        incompleteness limit of the reduced model. ``None`` if there is none.
    coverage : float
        Share (0–1) of the measured response of all dofs, each dof and each line
        weighted equally, that a fixed linear combination of the kept dofs' responses
        reproduces over the band (1 when every dof is kept).
    complete_in_band : bool
        The limiting frequency is above the band (or absent).
    margin : float
        Smallest ratio, over the band, of the sub-matrix's smallest singular value to its
        noise floor. With a margin of a few or more the first-order prediction holds
        (tests: within 10 % of Monte Carlo). Below 1 some lines are noise-dominated: the
        error of C then has a heavy tail (near-singular noisy sub-matrices) and the
        prediction is no longer reliable in either direction.
    """

    dofs: tuple[int, ...]
    predicted_error: float
    limiting_frequency: float | None
    coverage: float
    complete_in_band: bool
    margin: float

    @property
    def size(self) -> int:
        """Number of dofs kept."""
        return len(self.dofs)


def _key(c: Candidate) -> tuple[bool, bool, float, tuple[int, ...]]:
    """Ranking: finite errors first, then complete in band, then by predicted error."""
    return (not np.isfinite(c.predicted_error), not c.complete_in_band, c.predicted_error, c.dofs)


@dataclass(frozen=True, eq=False)
class Advice:
    """Ranked dof subsets (see :func:`advise_dofs`).

    Attributes
    ----------
    ranking : list of Candidate
        The ``top`` best candidates of every size, merged, best first: candidates whose
        limiting frequency lies inside the band come after the others (and singular
        sub-matrices, with infinite error, last); each group is sorted by predicted
        error.
    by_size : dict of int to list of Candidate
        The ``top`` best candidates of each size, best first.
    search : dict of int to str
        ``"exhaustive"`` or ``"exchange"`` for each size.
    band : tuple of float
        The band (Hz) of the regression lines.
    n_dofs : int
        Number of measured dofs.
    noise_level : float or None
        Relative noise level used (given or estimated), if the relative model was used.
    noise_model : str
        ``"given"``, ``"relative"`` or ``"absolute"`` (estimated; see
        :func:`bayesdsm.diagnostics.estimate_noise`).
    noise_std : ndarray, shape (n_freq, n, n)
        Absolute complex sd of the receptance's elements used.
    """

    ranking: list[Candidate]
    by_size: dict[int, list[Candidate]]
    search: dict[int, str]
    band: tuple[float, float]
    n_dofs: int
    noise_level: float | None
    noise_model: str
    noise_std: np.ndarray

    def best(self, size: int) -> Candidate:
        """The best candidate with ``size`` dofs."""
        if size not in self.by_size:
            raise ValueError(f"size must be one of {sorted(self.by_size)}; received {size!r}")
        return self.by_size[size][0]

    def tradeoff(self) -> tuple[np.ndarray, np.ndarray]:
        """Sizes and the predicted error of the best candidate of each, ascending size."""
        sizes = np.array(sorted(self.by_size))
        return sizes, np.array([self.best(int(s)).predicted_error for s in sizes])

    def recommend(self, max_error: float = 0.1) -> Candidate | None:
        """The largest complete-in-band subset with predicted error ≤ ``max_error``."""
        tol = v.real(max_error, "max_error", minimum=0.0, strict=True)
        for s in sorted(self.by_size, reverse=True):
            ok = [c for c in self.by_size[s] if c.complete_in_band and c.predicted_error <= tol]
            if ok:
                return ok[0]
        return None

    def report(self, max_error: float = 0.1) -> str:
        """A short plain-text report: the trade-off and the recommendation."""
        lines = [
            f"{self.n_dofs} measured dofs; regression band {self.band[0]:.4g}-{self.band[1]:.4g} Hz"
        ]
        lines.append(describe_noise(self.noise_model, self.noise_level, self.noise_std))
        lines.append(
            "size  best dofs                    pred. error  f_lim (Hz)  coverage  margin  search"
        )
        for s in sorted(self.by_size):
            c = self.best(s)
            fl = "-" if c.limiting_frequency is None else f"{c.limiting_frequency:.4g}"
            mark = "*" if c.margin < 1 else " "
            lines.append(
                f"{s:4d}  {str(list(c.dofs)):27s}  {c.predicted_error:11.3g}  "
                f"{fl:>10s}  {c.coverage:8.3f}  {c.margin:6.3g}{mark} {self.search[s]}"
            )
        if any(self.best(k).margin < 1 for k in self.by_size):
            lines.append(
                "* margin < 1: some lines are noise-dominated; the error there has a heavy "
                "tail and the prediction is rough"
            )
        rec = self.recommend(max_error)
        lines.append(
            f"recommended (largest set with predicted error <= {max_error:g}, complete in band): "
            + ("none" if rec is None else f"{list(rec.dofs)} ({rec.predicted_error:.3g})")
        )
        return "\n".join(lines)


def advise_dofs(
    H: np.ndarray,
    freqs: np.ndarray | None = None,
    *,
    kind: str = "receptance",
    noise: float | np.ndarray | None = None,
    sizes: object = None,
    band: tuple[float, float] | None = None,
    top: int = 10,
) -> Advice:
    """Rank subsets of the measured dofs for DSM identification of a viscous C.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex, or FRFData
        Measured square FRF matrix, convention ``exp(+jωt)``; an
        :class:`bayesdsm.io.FRFData` gives ``freqs`` and ``kind`` too.
    freqs : ndarray, shape (n_freq,), optional
        Lines in Hz (omit with an ``FRFData``).
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``.
    noise : None, float or ndarray
        As in :func:`bayesdsm.diagnose`: ``None`` estimates it from the data (relative
        or absolute model); a float ``r`` means sd ``r·|H|``; an array gives absolute sds.
    sizes : iterable of int, optional
        Subset sizes to consider (default ``2 … n``).
    band : (float, float), optional
        Lines ``f_lo ≤ f ≤ f_hi`` (Hz) used in the regression of C (default: all); at
        least :func:`bayesdsm._prepare.min_lines` ``(1) = 3`` of them.
    top : int
        Candidates kept per size.

    Returns
    -------
    Advice

    Notes
    -----
    *Predicted error* (first order). For the sub-matrix ``H_a`` with ``S = H_a⁻¹``,
    ``δS = −S δH S``; for circular complex noise with independent elements of sd
    ``σ_bc`` on every line, ``var δL_ij(ω_k) = ½ (|S|∘² σ∘² |S|∘²)_ij``. The regression
    of the seed's Eq. 4 is ``C_ij = Σ_k ω_k L_ij(ω_k) / Σ_k ω_k²``, so
    ``var C_ij = Σ_k ω_k² var δL_ij(ω_k) / (Σ_k ω_k²)²`` and
    ``predicted_error = √(Σ_ij var C_ij) / ‖C‖_F`` with ``‖C‖²_F`` estimated without bias
    as ``‖Ĉ‖²_F − Σ var C_ij`` (floored at 1 % of ``‖Ĉ‖²_F``). It is the variance
    error against the noise-free reduced model's C; it does not include the bias of an
    incomplete model (see ``limiting_frequency`` and ``complete_in_band``). First order
    holds where the smallest singular value of ``H_a`` stays above the noise floor across
    the band (``margin``); on noise-dominated lines the true error has a heavy tail and
    the prediction fails either way (ratios of 0.3 to 45 to Monte Carlo were seen on the
    12-point FE beam at margins below 0.1).

    *Search.* A size with at most ``MAX_EXHAUSTIVE`` subsets is enumerated. Otherwise
    greedy paths, forward selection (add the dof that keeps the predicted error smallest)
    from each of the 8 best single dofs and backward elimination (drop the dof whose
    removal helps most) from all dofs, are each refined by single exchanges (swap one
    kept dof for one left out, best improvement first) until no exchange improves, as
    in Fedorov's exchange algorithm for optimal designs. The result is a local optimum
    under exchanges, not a guaranteed global one; every subset evaluated is ranked.

    *Cost.* Subsets are scored in vectorised batches (one batched SVD and inverse per
    batch: the SVD is most of the time), batches on up to 2 threads; the result does not
    depend on the number of threads.
    """
    m = prepare(H, freqs, kind=kind, noise=noise, nonsingular=False)
    f, n = m.freqs, m.shape[2]
    size_list = _sizes(sizes, n)
    top = v.positive_int(top, "top")
    sel, band_t = _band(band, f)
    sigma, level, model = receptance_noise(m)
    if sigma is None:
        raise ValueError(f"H has {f.size} lines: too few to estimate the noise; pass noise= explicitly")
    ev = _Evaluator(m.receptance, sigma, f, sel, band_t)
    by_size: dict[int, list[Candidate]] = {}
    search: dict[int, str] = {}
    for s in size_list:
        if math.comb(n, s) <= MAX_EXHAUSTIVE:
            cands = ev.evaluate(list(itertools.combinations(range(n), s)))
            search[s] = "exhaustive"
        else:
            cands = _exchange_search(ev, n, s)
            search[s] = "exchange"
        by_size[s] = sorted(cands, key=_key)[:top]
    ranking = sorted((c for cs in by_size.values() for c in cs), key=_key)
    return Advice(
        ranking=ranking,
        by_size=by_size,
        search=search,
        band=band_t,
        n_dofs=n,
        noise_level=level,
        noise_model=model,
        noise_std=sigma,
    )


def _sizes(sizes: object, n: int) -> list[int]:
    if sizes is None:
        return list(range(2, n + 1)) if n >= 2 else [1]
    if isinstance(sizes, (int, np.integer)) and not isinstance(sizes, bool):
        sizes = [sizes]
    try:
        vals = list(sizes)  # type: ignore[call-overload]
    except TypeError as exc:
        raise TypeError(f"sizes must be an iterable of int; received {sizes!r}") from exc
    out = []
    for s in vals:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 1 <= s <= n:
            raise ValueError(f"sizes must hold ints in [1, {n}]; received {vals!r}")
        out.append(int(s))
    if not out:
        raise ValueError("sizes must not be empty")
    return sorted(set(out))


def _band(band: object, f: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
    if band is None:
        return np.ones(f.size, dtype=bool), (float(f[0]), float(f[-1]))
    try:
        lo, hi = (float(x) for x in band)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"band must be a pair (f_lo, f_hi) in Hz; received {band!r}") from exc
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"band must have finite f_lo < f_hi; received {band!r}")
    sel = (f >= lo) & (f <= hi)
    if sel.sum() < min_lines(1):
        raise ValueError(
            f"band {band!r} holds {int(sel.sum())} line(s) of freqs ({f[0]:g}-{f[-1]:g} Hz); "
            f"the viscous regression needs at least {min_lines(1)}"
        )
    return sel, (lo, hi)


class _Evaluator:
    """Batched scoring of subsets of one FRF matrix."""

    def __init__(
        self,
        Hr: np.ndarray,
        sigma: np.ndarray,
        f: np.ndarray,
        sel: np.ndarray,
        band: tuple[float, float],
    ) -> None:
        self.H, self.sigma, self.f, self.sel, self.band = Hr, sigma, f, sel, band
        self.var = sigma**2
        # the band's lines are contiguous (f is increasing): a slice keeps views, not copies
        k = np.flatnonzero(sel)
        self.lines = slice(int(k[0]), int(k[-1]) + 1)
        w = v.omega(f[sel])
        self.w = w
        self.w2sum = float(np.sum(w**2))
        # Gram matrix of the responses over the band (coverage): every line scaled to unit
        # Frobenius norm (off-resonance lines count as much as resonances), rows to unit norm
        Hb = Hr[sel] / np.linalg.norm(Hr[sel], axis=(1, 2))[:, None, None]
        X = np.moveaxis(Hb, 1, 0).reshape(Hr.shape[1], -1)
        G = X @ X.conj().T
        d = np.sqrt(np.real(np.diag(G)))
        d = np.where(d > 0, d, 1.0)
        self.G = G / np.outer(d, d)
        self.cache: dict[tuple[int, ...], Candidate] = {}

    def evaluate(self, subsets: list[tuple[int, ...]]) -> list[Candidate]:
        new = [t for t in dict.fromkeys(tuple(sorted(x)) for x in subsets) if t not in self.cache]
        if new:
            s = len(new[0])
            chunk = max(1, _CHUNK // (self.f.size * s * s))
            parts = [new[i : i + chunk] for i in range(0, len(new), chunk)]
            workers = min(_WORKERS, os.cpu_count() or 1, len(parts))
            if workers == 1:
                scored = [self._score(p) for p in parts]
            else:  # LAPACK's batched svd/inv release the GIL; chunks are independent
                with ThreadPoolExecutor(max_workers=workers) as pool:
                    scored = list(pool.map(self._score, parts))
            for cands in scored:  # inserted in order: the same cache whatever the threads
                self.cache.update((c.dofs, c) for c in cands)
        return [self.cache[tuple(sorted(x))] for x in subsets]

    def _score(self, subsets: list[tuple[int, ...]]) -> list[Candidate]:
        """Score a batch of subsets of one size; arrays are (n_freq, B, s, s), line first."""
        idx = np.array(subsets)  # (B, s)
        rows, cols = idx[:, :, None], idx[:, None, :]
        Hs = self.H[:, rows, cols]  # (K, B, s, s), a fresh array
        var = self.var[:, rows, cols]
        sv = np.linalg.svd(Hs, compute_uv=False)  # (K, B, s)
        floor = floor_from_var(var)  # (K, B)
        # prediction over the band
        band = self.lines
        Hb, varb, svb = Hs[band], var[band], sv[band]
        ok = svb[..., -1] > v.SINGULAR_RCOND * svb[..., 0]
        Hb[~ok] = np.eye(idx.shape[1])  # singular lines: any invertible stand-in (inf below)
        S = np.linalg.inv(Hb)
        w = self.w
        # var C_ij = Σ_k ω_k² var L_ij(ω_k) / (Σ_k ω_k²)², summed over ij
        V = np.tensordot(w**2, dsm_var_total(S, varb), axes=(0, 0)) / self.w2sum**2
        Chat = np.tensordot(w, S.imag, axes=(0, 0)) / self.w2sum  # (B, s, s)
        c2 = np.sum(Chat**2, axis=(1, 2))
        with np.errstate(divide="ignore", invalid="ignore"):
            pred = np.sqrt(V / np.maximum(c2 - V, 1e-2 * c2))
        pred = np.where(np.all(ok, axis=0) & np.isfinite(pred), pred, np.inf)
        cov = self._coverage(idx)
        with np.errstate(divide="ignore"):
            margin = np.min(svb[..., -1] / floor[band], axis=0)
        sv_min = sv[..., -1]
        out = []
        for b, t in enumerate(subsets):
            fl = limiting_frequency(sv_min[:, b], self.f, floor[:, b])
            out.append(
                Candidate(
                    dofs=tuple(int(i) for i in t),
                    predicted_error=float(pred[b]),
                    limiting_frequency=fl,
                    coverage=float(cov[b]),
                    complete_in_band=fl is None or fl > self.band[1],
                    margin=float(margin[b]),
                )
            )
        return out

    def _coverage(self, idx: np.ndarray) -> np.ndarray:
        n = self.G.shape[0]
        B, s = idx.shape
        if s == n:
            return np.ones(B)
        rest = np.array([[j for j in range(n) if j not in set(row)] for row in idx])
        Gaa = self.G[idx[:, :, None], idx[:, None, :]]
        Gab = self.G[idx[:, :, None], rest[:, None, :]]
        try:
            X = np.linalg.solve(Gaa, Gab)
        except np.linalg.LinAlgError:
            X = np.linalg.pinv(Gaa) @ Gab
        explained = np.real(np.einsum("bai,bai->b", Gab.conj(), X))
        return (s + np.clip(explained, 0.0, n - s)) / n


def _exchange_search(ev: _Evaluator, n: int, s: int) -> list[Candidate]:
    """Greedy paths to size ``s``, each refined by single exchanges; all evaluated subsets."""
    singles = sorted(ev.evaluate([(j,) for j in range(n)]), key=_key)[:_STARTS]
    starts = {_greedy(ev, n, s, c.dofs) for c in singles} | {_greedy(ev, n, s, tuple(range(n)))}
    for start in sorted(starts):
        best = ev.evaluate([start])[0]
        for _ in range(_MAX_EXCHANGES):
            out_set = [j for j in range(n) if j not in best.dofs]
            trials = [tuple(sorted(set(best.dofs) - {i} | {j})) for i in best.dofs for j in out_set]
            if not trials:
                break
            cand = min(ev.evaluate(trials), key=_key)
            if _key(cand) >= _key(best):
                break
            best = cand
    return [c for t, c in ev.cache.items() if len(t) == s]


def _greedy(ev: _Evaluator, n: int, s: int, start: tuple[int, ...]) -> tuple[int, ...]:
    """From ``start``, add (if smaller than s) or drop (if larger) the best dof until size s."""
    current = start
    forward = len(start) < s
    while len(current) != s:
        if forward:
            trials = [tuple(sorted(current + (j,))) for j in range(n) if j not in current]
        else:
            trials = [tuple(j for j in current if j != i) for i in current]
        current = min(ev.evaluate(trials), key=_key).dofs
    return current
