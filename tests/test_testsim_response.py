"""Exact time-domain responses against closed forms and an independent integrator."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as ss

import bayesdsm as bd
from bayesdsm.systems import random_system
from bayesdsm.testsim import blocks, discrete_frf, periodic_response, pseudo_random, simulate

#: Exact discretisations: only round-off of O(10²)-term sums and of exp() remains.
EXACT = 1e-11


def one_dof(m=2.0, k=3.0e4, c=6.0):
    return bd.System(np.eye(1) * m, np.eye(1) * k, np.eye(1) * c)


def relmax(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def state_space(s):
    n = s.n
    Mi = np.linalg.inv(s.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ s.K, -Mi @ s.C]])
    B = np.vstack([np.zeros((n, n)), Mi])
    Cs = {
        "displacement": (np.hstack([np.eye(n), np.zeros((n, n))]), np.zeros((n, n))),
        "velocity": (np.hstack([np.zeros((n, n)), np.eye(n)]), np.zeros((n, n))),
        "acceleration": (np.hstack([-Mi @ s.K, -Mi @ s.C]), Mi),
    }
    return A, B, Cs


@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_one_dof_step_response_closed_form(hold):
    # A constant force is represented exactly by both holds.
    s = one_dof()
    m, k, c = 2.0, 3.0e4, 6.0
    fs, n = 500.0, 1500
    t = np.arange(n) / fs
    w = np.sqrt(k / m)
    z = c / (2 * np.sqrt(k * m))
    wd = w * np.sqrt(1 - z**2)
    e = np.exp(-z * w * t)
    x = (1 - e * (np.cos(wd * t) + z / np.sqrt(1 - z**2) * np.sin(wd * t))) / k
    vel = e * np.sin(wd * t) * w / (k * np.sqrt(1 - z**2))
    acc = (e * (np.cos(wd * t) - z / np.sqrt(1 - z**2) * np.sin(wd * t))) * w**2 / k
    u = np.ones((n, 1))
    for out, ref in [("displacement", x), ("velocity", vel), ("acceleration", acc)]:
        y = simulate(s, u, fs, output=out, hold=hold)[:, 0]
        assert relmax(y, ref) < EXACT, out


def test_free_free_step_response_modal_closed_form():
    # Undamped-mode expansion (C = 5e-5 K is proportional): rigid part F t²/2 / m_tot
    # projected, elastic parts (φφᵀ/ω²)(1 − e^{−ζωt}(cos + ζ/√(1−ζ²) sin)).
    s = bd.seed_6dof()
    fs, n = 400.0, 1200
    t = np.arange(n) / fs
    lam, phi = sla.eigh(s.K, s.M)
    lam[0] = 0.0
    u = np.zeros((n, 6))
    u[:, 2] = 1.0
    x = np.zeros((n, 6))
    for r in range(6):
        g = phi[:, r] * phi[2, r]
        if r == 0:
            x += np.outer(t**2 / 2, g)
            continue
        w = np.sqrt(lam[r])
        z = 5e-5 * w / 2
        wd = w * np.sqrt(1 - z**2)
        resp = 1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / np.sqrt(1 - z**2) * np.sin(wd * t))
        x += np.outer(resp / w**2, g)
    y = simulate(s, u, fs)
    assert relmax(y, x) < EXACT


@pytest.mark.parametrize("name", ["random4", "seed6"])
@pytest.mark.parametrize("output", ["displacement", "velocity", "acceleration"])
def test_simulate_matches_lsim_linear_interpolation(name, output, rng):
    # scipy.signal.lsim interpolates the input linearly and integrates exactly (expm).
    s = random_system(4, seed=1) if name == "random4" else bd.seed_6dof()
    A, B, Cs = state_space(s)
    C, D = Cs[output]
    fs = 800.0
    u = rng.standard_normal((400, s.n))
    _, y_ref, _ = ss.lsim((A, B, C, D), u, np.arange(400) / fs)
    y = simulate(s, u, fs, output=output)
    assert relmax(y, y_ref) < 1e-10


def test_simulate_subsets_and_batches(rng):
    s = random_system(4, seed=2)
    u = rng.standard_normal((3, 200, 2))
    y = simulate(s, u, 500.0, inputs=[1, 3], outputs=[0, 2])
    full = np.zeros((3, 200, 4))
    full[..., [1, 3]] = u
    y_full = simulate(s, full, 500.0)
    assert y.shape == (3, 200, 2)
    np.testing.assert_allclose(y, y_full[..., [0, 2]], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(y[1], simulate(s, u[1], 500.0, inputs=[1, 3], outputs=[0, 2]))


@pytest.mark.parametrize("hold", ["foh", "zoh"])
@pytest.mark.parametrize("output", ["displacement", "acceleration"])
def test_discrete_frf_is_the_steady_state_of_simulate(hold, output):
    # Repeat one multisine period until the transient has died (e^{-ζωt} < 1e-14), then
    # the DFT ratio of the last period is the sampled system's FRF on those lines.
    s = random_system(3, seed=5, zeta=(0.05, 0.08))
    fs, n = 256.0, 256
    u = pseudo_random(n, fs, n_in=1, seed=1)[0]
    reps = 40
    y = simulate(s, np.tile(u, (reps, 3)) * np.array([0.0, 1.0, 0.0]), fs, output=output, hold=hold)
    Y = np.fft.rfft(y[-n:], axis=0)[1:-1]
    U = np.fft.rfft(u[:, 0])[1:-1]
    f = np.fft.rfftfreq(n, 1 / fs)[1:-1]
    Hd = discrete_frf(s, f, fs, output=output, hold=hold)[:, :, 1]
    assert relmax(Y / U[:, None], Hd) < 1e-9


def test_discrete_frf_converges_to_the_continuous_frf():
    # Error of the hold is O((ωh)²): doubling fs divides it by about 4.
    s = random_system(3, seed=5)
    f = np.linspace(1.0, 60.0, 50)
    H = s.frf(f)
    errs = [relmax(discrete_frf(s, f, fs), H) for fs in (500.0, 1000.0, 2000.0)]
    assert 3.5 < errs[0] / errs[1] < 4.5 and 3.5 < errs[1] / errs[2] < 4.5


@pytest.mark.parametrize("structural", [False, True])
def test_periodic_response_is_H_times_F_exactly(structural):
    # Direct sum of the steady-state sinusoids, no FFT: y = Σ Re(H A e^{jφ} e^{jωt}).
    s0 = random_system(3, seed=9)
    s = bd.System(s0.M, s0.K, s0.C, 0.02 * s0.K if structural else None)
    fs, n = 200.0, 100
    gen = np.random.default_rng(4)
    lines = np.array([3, 7, 11, 20])
    amp = gen.uniform(0.5, 2.0, lines.size)
    ph = gen.uniform(0, 2 * np.pi, lines.size)
    t = np.arange(n) / fs
    w = 2 * np.pi * lines * fs / n
    u = (amp * np.cos(np.outer(t, w) + ph)).sum(axis=1)
    H = s.frf(lines * fs / n, "mobility")
    phasors = H[:, :, 0] * (amp * np.exp(1j * ph))[:, None]
    y_ref = np.einsum("tk,ko->to", np.exp(1j * np.outer(t, w)), phasors).real
    y = periodic_response(s, u[:, None], fs, inputs=[0], output="velocity")
    assert relmax(y, y_ref) < EXACT


def test_periodic_response_rigid_body_zero_hz():
    s = bd.seed_6dof()
    u = np.zeros((64, 6))
    u[0, 0] = 1.0  # has a mean: its acceleration limit is the rigid-body projector
    a = periodic_response(s, u, 64.0, output="acceleration")
    # The mean acceleration of every mass is F_mean / m_total.
    np.testing.assert_allclose(a.mean(axis=0), np.full(6, (1 / 64) / 6.0), rtol=1e-12)
    with pytest.raises(ValueError, match="unbounded"):
        periodic_response(s, u, 64.0, output="displacement")


def test_blocks_and_validation():
    x = np.arange(2 * 25 * 1, dtype=float).reshape(2, 25, 1)
    b = blocks(x, 10, discard=3)
    assert b.shape == (4, 10, 1)
    np.testing.assert_array_equal(b[0, :, 0], np.arange(3, 13))
    np.testing.assert_array_equal(b[2, :, 0], np.arange(28, 38))
    with pytest.raises(ValueError, match="holds no block"):
        blocks(x, 30)
    s = random_system(2, seed=0)
    with pytest.raises(ValueError, match="viscously damped"):
        simulate(bd.System(s.M, s.K, D=0.01 * s.K), np.ones((10, 2)), 100.0)
    with pytest.raises(ValueError, match="inputs must be given"):
        simulate(s, np.ones((10, 1)), 100.0)
    with pytest.raises(ValueError, match="inputs"):
        simulate(s, np.ones((10, 1)), 100.0, inputs=[5])
    with pytest.raises(ValueError, match="output must be one of"):
        simulate(s, np.ones((10, 2)), 100.0, output="strain")
    with pytest.raises(ValueError, match="hold must be one of"):
        simulate(s, np.ones((10, 2)), 100.0, hold="cubic")
    with pytest.raises(ValueError, match="fs must be finite"):
        simulate(s, np.ones((10, 2)), -1.0)
    with pytest.raises(TypeError, match="forces must be real"):
        simulate(s, np.ones((10, 2)) * 1j, 100.0)
    with pytest.raises(ValueError, match="forces must be finite"):
        simulate(s, np.full((10, 2), np.nan), 100.0)
    with pytest.raises(TypeError, match="system must be"):
        simulate("not a system", np.ones((10, 2)), 100.0)
