"""compare_tests and criticize of measured rows/columns, on the real UFSC records.

The hammer row H(3, j) and the shaker column H(j, 2) of the UFSC beam
(lucas-schroeder/Master_program_UFSC, MIT; read from ``../shared/data/ufsc-beam``, never
copied) with one known effect injected into the shaker column: a gain or a reversed
polarity at one point, a delay at one point (exact on the measured numbers), and a
roving sensor's mass, an exponential window and a truncated record through the modal
model (the difference of two predictions added to the measurement). The criticism must
name the effect at the injected point. Without injection it must give the real causes
the study found by hand (``docs/ufsc_beam.md``): the force cell's reversed sign (a gain
near −0.9 on the column's force channel at point 2) and the attachment at point 2
(a stiffening of order 4e4 N/m).

CI runs a 12-point subset on 10–300 Hz (speed); the slow set uses all 30 points.
"""

import os
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import io as bio
from bayesdsm.criticism.crosstests import cross_model
from bayesdsm.criticism.modal_effects import State


def _data_dir() -> Path | None:
    here = Path(__file__).resolve()
    roots = [Path(os.environ["BAYESDSM_DATA"])] if os.environ.get("BAYESDSM_DATA") else []
    roots += [p / "shared" / "data" for p in here.parents[2:4]]
    return next((r / "ufsc-beam" for r in roots if (r / "ufsc-beam" / "hammer").is_dir()), None)


DATA = _data_dir()
pytestmark = pytest.mark.skipif(DATA is None, reason="UFSC beam data absent")
SMALL = [2, 3, 5, 8, 11, 14, 19, 22, 25, 28, 31, 33]
SMALL_BAND = (10.0, 300.0)
FULL_BAND = (10.0, 590.0)


def _tests(nodes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.BayesDSMWarning)
        ham, sh = bio.read(DATA / "hammer"), bio.read(DATA / "shaker")
        nodes = nodes or sorted(r.reference.node for r in ham)
        row = bio.assemble(ham, rows=[3], cols=nodes, band=(1, 800))
        col = bio.assemble(sh, rows=nodes, cols=[2], band=(1, 800))
    return row, col, nodes


class Injector:
    """Inject one effect into the shaker column (other), exactly or through the model.

    The injections through the model add ``P(s + effect) − P(s)`` to the measurement,
    where ``s`` is the model ``compare_tests`` fitted to the uninjected records (force
    gain, attachment, record length, ...). At that state the model's peaks sit where
    the measured peaks are; at the bare base model (no attachment) they do not, and a
    frequency shift made there is a dipole beside the measured peak, not a move of it
    (a 20 g sensor injected at the base state was estimated at +4.5 g).
    """

    def __init__(self, row, col, nodes, band, null=None):
        self.row, self.col, self.nodes, self.band = row, col, nodes, band
        cm, Y, w, info = cross_model(row, col, band=band)
        if null is None:
            P = cm.predict(info["state"])
            g = np.real(np.sum(w[:, None] ** 2 * np.conj(P) * Y)) / np.sum(
                w[:, None] ** 2 * np.abs(P) ** 2
            )
            state = info["state"].with_values(("gain",), [g])
        else:
            e = null.extended
            state = State(e["q"], e["gain_per_point"], e["delay_per_point_s"], e["u"])
        self.cm, self.keep, self.state, self.Y, self.w = cm, info["keep"], state, Y, w

    def __call__(self, kind, point, value):
        H, f = self.col.H.copy(), self.col.freqs
        if kind == "gain":
            H[:, self.nodes.index(point), 0] *= value
        elif kind == "delay":
            H[:, self.nodes.index(point), 0] *= np.exp(-2j * np.pi * f * value)
        else:
            s = self.state
            s2 = {
                "roving_mass": lambda: s.with_values(("m_sensor",), [s.q[3] + value]),
                "window": lambda: s.with_values(("shift",), [s.q[5] - 1.0 / value]),
                "truncation": lambda: replace(s, u=1.0 / value),
            }[kind]()
            H[self.keep, :, 0] += self.cm.predict(s2) - self.cm.predict(s)
        return replace(self.col, H=H)


#: injected effect -> (finding's effect, estimate key, value as the estimate reports it)
EXPECT = {
    "gain": ("channel_gain", "gain", lambda v: v),
    "delay": ("channel_delay", "delay_s", lambda v: v),
    "roving_mass": ("roving_mass", "added_mass", lambda v: v),
    "window": ("exponential_window", "decay_per_s", lambda v: 1.0 / v),
    "truncation": ("leakage", "record_length_s", lambda v: v),
}


def _named(c, kind, point, nodes):
    """The accepted finding of the injected effect at the injected point, or None."""
    effect = EXPECT[kind][0]
    want = () if point is None else (bio.Dof(point, "+Z"),)
    for fd in c.findings[: c.checks["n_accepted"]]:
        if fd.effect == effect and fd.location == want:
            return fd
    return None


@pytest.fixture(scope="module")
def null_small():
    row, col, _ = _tests(SMALL)
    return bd.compare_tests(row, col, band=SMALL_BAND, seed=0)


@pytest.fixture(scope="module")
def small(null_small):
    row, col, nodes = _tests(SMALL)
    return row, col, nodes, Injector(row, col, nodes, SMALL_BAND, null_small)


def test_null_names_the_known_real_causes(null_small):
    """No injection: the force cell's sign first, then the attachment at point 2."""
    c = null_small
    causes = c.checks["causes"]
    p2 = (bio.Dof(2, "+Z"),)
    assert causes[0] == ("channel_gain", p2)
    g = c.findings[0]
    assert -1.1 < g.estimate["gain"] < -0.7  # the study: -0.83 .. -0.89
    assert ("attachment", p2) in causes
    att = next(f for f in c.findings if f.effect == "attachment")
    assert att.estimate["added_stiffness"] > 0  # a stiffening (the study: 3.8e4 N/m)
    # nothing is named at a roving point of the column
    assert all(loc in ((), p2) for _, loc in causes)
    rep = c.report()
    assert "cannot separate" in rep and "channel_gain" in rep


def test_null_names_only_the_known_real_causes(null_small):
    """Nothing beyond the force cell, the attachment and the windows (issue 13 item 5)."""
    known = {"channel_gain", "attachment", "exponential_window", "leakage"}
    assert {e for e, _ in null_small.checks["causes"]} <= known
    # leakage, where named, is the shaker's own record: T = 1/resolution = 1 s (header)
    for fd in null_small.findings[: null_small.checks["n_accepted"]]:
        if fd.effect == "leakage":
            assert fd.estimate["record_length_s"] == pytest.approx(1.0, rel=0.05)


@pytest.mark.parametrize(
    "kind, point, value",
    [
        ("gain", 8, 2.0),
        pytest.param("gain", 14, -1.0, marks=pytest.mark.slow),
        pytest.param("delay", 22, 5e-4, marks=pytest.mark.slow),
    ],
)
def test_injected_channel_effect_is_named_at_its_point(small, kind, point, value):
    row, _, nodes, inject = small
    eff = ("channel_gain", "attachment") + (("channel_delay",) if kind == "delay" else ())
    c = bd.compare_tests(row, inject(kind, point, value), band=SMALL_BAND, seed=0, effects=eff)
    fd = _named(c, kind, point, nodes)
    assert fd is not None, c.checks["causes"]
    key = EXPECT[kind][1]
    # the estimate is the injected value times the point's own real mismatch (≲ 15 %)
    assert fd.estimate[key] == pytest.approx(value, rel=0.2)


@pytest.fixture(scope="module")
def row_null(small):
    """criticize of the uninjected 12-point hammer row."""
    return bd.criticize(small[0], seed=0)


@pytest.fixture(scope="module")
def row_delay19(small):
    """criticize of the 12-point hammer row with a 0.4 ms delay injected at point 19."""
    row, _, nodes, _ = small
    H = row.H.copy()
    H[:, 0, nodes.index(19)] *= np.exp(-2j * np.pi * row.freqs * 4e-4)
    return bd.criticize(replace(row, H=H), seed=0)


def _delay19(c):
    p19 = (bio.Dof(19, "+Z"),)
    return next(f for f in c.findings[: c.checks["n_accepted"]] if f.location == p19)


@pytest.mark.slow
def test_criticize_row_dispatch_names_a_delay_at_its_point(row_delay19):
    """criticize(FRFData row): one test sees a delay once the point's residues are refitted.

    A delay is absorbed by free complex residues; the row's fit has real residues,
    which absorb what they can of it (the real part of ``e^{−jω_rτ}`` at each mode:
    the residues of point 19 shrink by up to 60 % with 0.4 ms). Read off those fitted
    residues the delay was not found; the candidate refits the point's real residues
    with each trial delay (``measured._SelfModel.refit``).
    """
    c = row_delay19
    assert c.checks["model"] == "modal"
    fd = _delay19(c)
    assert fd.effect == "channel_delay"
    assert "absorbed by that point's residues" in c.report()


@pytest.mark.slow
def test_criticize_row_delay_interval_covers_it(row_delay19, row_null):
    """The 90 % interval covers the injected 0.4 ms plus the point's own delay.

    The convention of the seeded set (:func:`truth`): an injection adds to what the real
    record already reads. Point 19 of the uninjected row reads about 47 µs by the same
    estimator (residues refitted; not named: a phase misfit, not a linear phase), and the
    injected row read 445 µs: the previous reading of a +11 % bias from the pole fit was
    wrong (the poles fitted without element 19, or with it de-delayed, give 447-448 µs).
    """
    own = row_null.checks["point_delay_s"][SMALL.index(19)]
    lo, hi = _delay19(row_delay19).interval["delay_s"]
    assert lo <= 4e-4 + own <= hi


@pytest.mark.slow
def test_criticize_uninjected_row_names_no_delay(row_null):
    """The uninjected row: no channel delay (issue 13: only the known real causes).

    The 69 µs read at point 33 before came from 650-800 Hz alone (every 50 Hz band below
    lost with it), where the base missed modes (the 642 Hz peak fitted at 623 Hz; 704 and
    762 Hz not among the peaks of |H|): ``fit_modes(refine=True)`` and the delay's
    constant-phase alternative (``measured._delay_candidate``).
    """
    assert row_null.checks["model"] == "modal"
    assert not any(e == "channel_delay" for e, _ in row_null.checks["causes"])


def test_bad_inputs_raise_before_work(small):
    row, col, _, _ = small
    with pytest.raises(TypeError, match="reference"):
        bd.compare_tests(row.H, col)
    square = replace(
        row,
        H=np.ones((row.H.shape[0], 2, 2), complex),
        rows=row.cols[:2],
        cols=row.cols[:2],
        reciprocal=np.zeros((2, 2), bool),
    )
    with pytest.raises(ValueError, match="other must be one row"):
        bd.compare_tests(row, square)
    with pytest.raises(ValueError, match="effects"):
        bd.compare_tests(row, col, effects=("no_such",))
    with pytest.raises(ValueError, match="settings"):
        bd.compare_tests(row, col, settings={"nope": 1.0})


def test_truncation_term_is_the_truncated_impulse_response():
    """The leakage term of one mode equals the transform of its impulse response cut at T."""
    from bayesdsm.criticism.modal_effects import CrossModel, State

    fr, z, T = np.array([20.0]), np.array([0.02]), 0.3
    model = bd.modal.ModalModel(fr, z, np.array([[1.0, 0.5]]), points=("a", "b"))
    f = np.linspace(5, 40, 36)
    cm = CrossModel(model, f, ("a", "b"), "a", "a", "receptance")
    s = State.neutral(2)
    trunc = cm.predict(replace(s, u=1.0 / T))
    # h(t) of H = φφ / (Ω² − ω² + 2jζΩω): φφ e^{−σt} sin(ω_d t) / ω_d; integrate to T
    W, sig = 2 * np.pi * fr[0], 2 * np.pi * fr[0] * z[0]
    wd = np.sqrt(W**2 - sig**2)
    t = np.linspace(0, T, 200001)
    h = np.exp(-sig * t) * np.sin(wd * t) / wd
    E = np.exp(-2j * np.pi * f[:, None] * t[None])
    ref = np.trapezoid(h[None] * E, t, axis=1)
    np.testing.assert_allclose(trunc[:, 0], ref, rtol=1e-6, atol=1e-9 * np.abs(ref).max())
    np.testing.assert_allclose(trunc[:, 1], 0.5 * ref, rtol=1e-6, atol=1e-9 * np.abs(ref).max())


# --------------------------------------------------------------------------- slow


@pytest.fixture(scope="module")
def full():
    row, col, nodes = _tests(None)
    return row, col, nodes, Injector(row, col, nodes, FULL_BAND)


@pytest.mark.slow
def test_speed_30_point_row(full):
    """≤ 5 min for a 30-point row (issue 13 item 7)."""
    row, col, _, _ = full
    t0 = time.perf_counter()
    bd.compare_tests(row, col, band=FULL_BAND, seed=0)
    assert time.perf_counter() - t0 < 300


def _seeded_cases(seed, n):
    gen = np.random.default_rng(seed)
    pts = [p for p in SMALL if p not in (2, 3)]
    kinds = ["gain", "gain_polarity", "delay", "roving_mass", "window", "truncation"]
    out = []
    for i in range(n):
        k = kinds[i % len(kinds)]
        p = int(gen.choice(pts))
        if k == "gain":
            out.append(("gain", p, float(gen.choice([0.4, 0.5, 2.0, 2.5]))))
        elif k == "gain_polarity":
            out.append(("gain", p, -1.0))
        elif k == "delay":
            out.append(("delay", p, float(gen.uniform(3e-4, 1e-3))))
        elif k == "roving_mass":
            out.append(("roving_mass", None, float(gen.uniform(0.01, 0.03))))
        elif k == "window":
            out.append(("window", None, float(gen.uniform(0.2, 0.5))))
        else:
            out.append(("truncation", None, float(gen.uniform(0.2, 0.4))))
    return out


def truth(null, kind, point, value, nodes):
    """The value an injection's 90 % interval must cover (the convention of the set).

    An injection is made on top of real records that already differ from the model:
    each point has its own real gain (5-8 %) and delay, and the roving-mass and window
    candidates have their own estimates on the uninjected records. The injected value
    is relative to that: a gain multiplies the point's own gain on the uninjected
    records' final model (``checks["point_gain"]``), a delay adds to its own delay, a
    sensor mass or a window's decay rate adds to the uninjected records' estimate of
    that effect. A truncation replaces the record length (a record cut at T is cut at T).
    """
    if kind == "gain":
        return value * null.checks["point_gain"][nodes.index(point)]
    if kind == "delay":
        return value + null.checks["point_delay_s"][nodes.index(point)]
    effect, key, conv = EXPECT[kind]
    if kind == "truncation":
        return conv(value)
    own = next((f.estimate[key] for f in null.findings if f.effect == effect), 0.0)
    return conv(value) + own


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured (these 12 seeded cases, 12-point subset, seed 0): named 10/12, "
    "covered 9/12. Gains, polarities, delays 6/6 named and covered. Windows 2/2 named and "
    "covered: tau 0.33 s (decay 4.98 [2.58, 7.38] /s, truth 2.92) and tau 0.48 s by the "
    "per-record rule (ΔELPD 88 ± 34 is 2.6 SE, but all 12 records gain; 1.75 [0.07, 3.43] "
    "covers 1.97). Roving mass not named: 11.5 g (ΔELPD 18 ± 33; 4.4 [-3.5, 12.3] g "
    "covers 7.6 g and 0: below what these 12 records resolve) and 26 g (382 ± 174, 2.2 "
    "SE; two thirds of it in one block, 8 of 12 records gain; 20.4 [13.6, 27.3] g covers "
    "22.3 g). Truncations 2/2 named; 0.3635 s covered by the exact per-fold refits "
    "(0.363506 [0.363270, 0.363743]); 0.2005 s not: 0.201598 [0.201333, 0.201864], "
    "accepted before the attachment, which ends 1.7 % softer than the injection's state "
    "(T alone at that state: 0.200519)",
)
def test_seeded_injections_named_and_covered(small, null_small):
    """Every injection named at its point; the 90 % interval covers it in ≥ 80 % of cases.

    On the 12-point subset (a full 30-point case takes minutes on a loaded machine).
    Covered: the interval holds :func:`truth` (the injection on the records' own value).
    """
    row, _, nodes, inject = small
    cases = _seeded_cases(13, 12)
    named, covered = 0, 0
    for kind, point, value in cases:
        c = bd.compare_tests(row, inject(kind, point, value), band=SMALL_BAND, seed=0)
        fd = _named(c, kind, point, nodes)
        if fd is None:
            continue
        named += 1
        lo, hi = fd.interval[EXPECT[kind][1]]
        covered += lo <= truth(null_small, kind, point, value, nodes) <= hi
    assert named == len(cases)
    assert covered >= 0.8 * len(cases)


def test_save_writes_a_modal_critique(null_small, tmp_path):
    """Critique.save of a compare_tests result: its report and a PNG of the misfits."""
    paths = null_small.save(tmp_path)
    assert [p.name for p in paths] == ["criticism.md", "criticism_misfit.png"]
    assert paths[0].read_text().startswith("# Comparison of two tests (modal model)")
    assert paths[1].read_bytes()[:4] == b"\x89PNG"


def test_compare_tests_is_exported():
    assert "compare_tests" in bd.__all__ and bd.compare_tests is bd.criticism.compare_tests
