"""criticize's naming rules and K-fold trust rule, on constructed comparisons (fast)."""

from types import SimpleNamespace

import numpy as np

from bayesdsm.criticism.compare import clear, delta
from bayesdsm.criticism.critique import _name
from bayesdsm.criticism.kfold import N_FOLDS, usable


def test_kfold_keeps_the_folds_that_were_fitted_and_trusts_at_most_one_dropped():
    n_b = 3 * N_FOLDS + 2
    ok = np.ones(n_b, bool)
    keep, trusted = usable(ok, ok)
    assert trusted and keep.all()
    one = ok.copy()
    one[np.arange(n_b) % N_FOLDS == 3] = False  # fold 3 of the effect model failed
    keep, trusted = usable(ok, one)
    assert trusted and np.array_equal(keep, one)
    two = one.copy()
    two[np.arange(n_b) % N_FOLDS == 5] = False  # and fold 5 of the base model
    assert not usable(two, one)[1]
    assert not usable(ok, np.zeros(n_b, bool))[1]


def _case(gains, adequate, base_ok):
    """Fake runs, scores and findings sorted best ΔELPD first, as criticize sorts them."""
    runs, scores, findings = [], [], []
    for k, (g, ok) in enumerate(zip(gains, adequate, strict=True)):
        g = np.asarray(g, float)
        d, se = delta(g, np.zeros_like(g))
        runs.append(SimpleNamespace(effect=SimpleNamespace(name=f"e{k}", nests=())))
        scores.append(SimpleNamespace(gain_b=g))
        findings.append(SimpleNamespace(reliable=True, adequate=ok, delta_elpd=d, delta_elpd_se=se))
    order = np.argsort([-f.delta_elpd for f in findings])
    pick = [[x[i] for i in order] for x in (runs, scores, findings)]
    return (*pick, SimpleNamespace(), base_ok)


def test_one_dominant_block_is_named_only_through_the_model_check():
    # One resonance block carries the gain: ΔELPD ≈ G ± G, never 4 SE.
    g = np.r_[5000.0, np.linspace(-30.0, 30.0, 16)]
    assert not clear(*delta(g, np.zeros_like(g)))
    flat = np.zeros(17)
    # base passes its check: nothing to name
    assert _name(*_case([g, flat], [True, True], True))[0] == "none"
    # base fails, the effect's model passes: named by the adequacy rule
    cause, tied, _, rule = _name(*_case([g, flat], [True, True], False))
    assert (cause, tied, rule) == ("e0", (), "adequacy")
    # base fails, but the effect's model fails too, and the adequate one gains < 4
    assert _name(*_case([g, flat + 0.1], [False, True], False))[0] == "none"
    # two adequate effects whose blockwise gains are not clearly different: tied
    cause, tied, _, _ = _name(*_case([g, 0.9 * g], [True, True], False))
    assert cause == "e0" and tied == ("e1",)


def test_clear_gain_is_named_by_delta_elpd_first():
    g = np.full(40, 10.0) + np.linspace(-1, 1, 40)
    cause, _, _, rule = _name(*_case([g, np.zeros(40)], [False, True], False))
    assert (cause, rule) == ("e0", "delta_elpd")


def test_delta_elpd_rule_false_positive_rate_on_heavy_tailed_nulls():
    # Seeded null: blockwise gains of an effect that is absent are centred slightly
    # below 0 (its extra parameters cost in LOO) with heavy tails (a few resonance
    # blocks of either sign: Student t with 2 dof, and with 1 dof, Cauchy). Ten
    # candidate effects per critique, 17 and 51 blocks. Bound: <= 1 % of critiques name
    # one (the rule's design: ~3e-5 per comparison for normal tails; heavy tails make
    # the SE larger with the sum, which keeps the rate low).
    rng = np.random.default_rng(13)
    for n_b in (17, 51):
        for dof in (1, 2):
            g = -0.3 + 20.0 * rng.standard_t(dof, size=(2000, 10, n_b))
            d = g.sum(-1)
            se = np.sqrt(n_b * g.var(-1, ddof=1))
            named = np.any(d > np.maximum(4.0 * se, 4.0), axis=1)
            assert named.mean() <= 0.01, (n_b, dof, named.mean())
