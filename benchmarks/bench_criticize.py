"""Speed of criticize on a 4-dof, 400-line dataset (issue 6: <= 2 min on this machine).

python benchmarks/bench_criticize.py

Prints wall and CPU seconds of criticize, and their ratio to a plain baseline run in the
same process: the deterministic DSM pipeline (bd.dsm) on the same data, repeated 100
times. The machine is shared: the CPU-time ratio is the robust number.
"""

import time

import bayesdsm as bd
from bayesdsm.criticism import hidden_case


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def main():
    import arviz  # noqa: F401  (import cost, ~3 s, kept out of the timings)

    for effect in ("none", "leakage", "unmeasured_mode"):
        case = hidden_case(effect, 5, n=4, n_freq=400)
        _, bw, bc = timed(lambda case=case: [bd.dsm(case.H, case.freqs) for _ in range(100)])
        res, w, c = timed(lambda case=case: bd.criticize(case.H, case.freqs, seed=0))
        print(
            f"{effect:16s} lines={case.freqs.size} n=4 cause={res.cause:16s} "
            f"criticize: {w:6.1f} s wall, {c:6.1f} s cpu; "
            f"ratio to 100 x dsm: {w / bw:7.0f} (wall), {c / bc:7.0f} (cpu)"
        )


if __name__ == "__main__":
    main()
