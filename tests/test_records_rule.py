"""The per-record naming rule of roving tests (``compare.clear_by_records``).

Its threshold is the Student-t quantile of the 4-SE normal tail, so for records whose
gains are independent and normal with mean 0 its false-call rate is that tail, 3.2e-5,
whatever the number of records; an effect seen in every record is clear, one seen in a
single record is not (that is the 4-SE rule's job).
"""

import numpy as np
import pytest
from scipy.stats import norm

from bayesdsm.criticism.compare import ELPD_FLOOR, N_SE, clear_by_records, records_t


@pytest.mark.parametrize("n", [12, 30])
def test_false_calls_on_null_records_are_the_4se_tail(n):
    # 20000 seeded null sets: expected calls 20000 * 3.2e-5 = 0.63; P(>= 6 | 0.63) ~ 1e-4
    gen = np.random.default_rng(5)
    g = gen.normal(size=(20000, n)) * 10.0
    calls = sum(clear_by_records(row) for row in g)
    assert calls <= 5
    # and the threshold is the quantile of that tail: an exact t sample at the edge
    t, t_crit = records_t(g[0])
    assert norm.sf(N_SE) == pytest.approx(3.167e-5, rel=1e-3)
    assert t_crit > N_SE  # heavier tails than the normal need a larger t


def test_an_effect_in_every_record_is_clear_and_one_in_a_single_record_is_not():
    gen = np.random.default_rng(1)
    every = 8.0 + gen.normal(size=12)  # 12 records each gaining about 8 nats
    assert clear_by_records(every)
    single = np.r_[300.0, gen.normal(size=11)]  # one record holds the evidence
    assert not clear_by_records(single)
    assert not clear_by_records(np.full(12, ELPD_FLOOR / 24))  # consistent but below the floor
    assert not clear_by_records(np.array([5.0, 6.0]))  # too few records for a t
