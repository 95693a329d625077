"""Single Hopf oscillator, Eq. (1), and split-cycle by frequency switching, Eq. (3)."""
import math

import numpy as np
import pytest
from cpg_network_testing import crossing_times, fundamental, run

from cpg_network.graph import CpgGraph
from cpg_network.hopf import half_cycle_durations, hopf_rhs, split_cycle_sigma
from cpg_network.network import REST_RADIUS_FRACTION, CpgNetwork, CpgParameters

OMEGA = 2.0 * math.pi * 9.0


def single(state, rho=0.7, bias=0.1, sigma=1.0, delta=0.0, lam=10.0, freq=9.0):
    g = CpgGraph(('right_flap',), (), name='single')
    p = CpgParameters(frequency_hz=freq, sigma=sigma, split_cycle_delta_rad_s=delta,
                      convergence_rate=lam, amplitudes_rad={'right_flap': rho},
                      biases_rad={'right_flap': bias})
    return CpgNetwork(g, p, state=np.array([state], dtype=float))


@pytest.mark.parametrize('state', [(1e-3, 0.0), (2.0, -1.5), (-0.1, 0.05), (0.0, 3.0)])
def test_converges_to_radius_rho_at_omega(state):
    net = single(state)
    run(net, 3.0)
    ts, pos, vel = run(net, 2.0)
    r = np.hypot(*net.state[0])
    assert r == pytest.approx(0.7, rel=1e-6)
    mean, amp, _ = fundamental(ts, pos[:, 0], OMEGA)
    assert mean == pytest.approx(0.1, abs=1e-6)
    assert amp == pytest.approx(0.7, rel=1e-4)
    # Frequency from upward crossings of u - a (interpolated): within 1e-6 relative.
    y = pos[:, 0] - 0.1
    k = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = ts[k] - y[k] * (ts[k + 1] - ts[k]) / (y[k + 1] - y[k])
    assert (len(tc) - 1) / (tc[-1] - tc[0]) == pytest.approx(9.0, rel=1e-5)


def test_radius_is_rho_sqrt_sigma():
    net = single((0.3, 0.0), sigma=0.25)
    run(net, 4.0)
    assert np.hypot(*net.state[0]) == pytest.approx(0.7 * 0.5, rel=1e-6)


@pytest.mark.parametrize('state', [(2.0, -1.5), (0.5, 0.5)])
def test_sigma_minus_one_converges_to_bias(state):
    net = single(state, sigma=-1.0, bias=-0.2)
    run(net, 2.5)
    pos, vel = net.outputs()
    # At rest up to the rest floor |x| = REST_RADIUS_FRACTION rho.
    floor = REST_RADIUS_FRACTION * 0.7
    assert pos[0] == pytest.approx(-0.2, abs=floor * 1.001)
    assert np.hypot(*net.state[0]) == pytest.approx(floor, rel=1e-9)
    assert abs(vel[0]) <= OMEGA * floor * 1.01


def test_flapping_returns_after_a_long_glide():
    """The rest floor bounds the recovery time: ln(1e3) / lambda = 0.69 s at lambda = 10."""
    net = single((0.7, 0.0), bias=0.0, sigma=-1.0)
    run(net, 12.0)
    assert abs(net.outputs()[0][0]) <= REST_RADIUS_FRACTION * 0.7 * 1.001
    p = net.parameters
    net.set_parameters(p.updated(sigma=1.0))
    ts, pos, _ = run(net, 2.6)
    assert np.max(np.abs(pos[-120:, 0])) == pytest.approx(0.7, rel=0.01)
    off = CpgNetwork(net.graph, p.updated(sigma=-1.0), state=[[0.7, 0.0]],
                     rest_radius_fraction=0.0)
    run(off, 12.0)
    assert np.hypot(*off.state[0]) < 1e-40      # without the floor: practically gone


def test_velocity_is_the_rhs():
    x = np.array([[0.3, -0.4], [1.0, 2.0]])
    f = hopf_rhs(x, np.array([0.5, 1.0]), 1.0, OMEGA, 10.0)
    eps = 1e-7
    # Directional check of the vector field against its definition.
    r2 = (x ** 2).sum(1) / np.array([0.25, 1.0])
    expect = np.stack([-10 * (r2 - 1) * x[:, 0] - OMEGA * x[:, 1],
                       OMEGA * x[:, 0] - 10 * (r2 - 1) * x[:, 1]], axis=1)
    assert np.allclose(f, expect, atol=eps)


def test_split_cycle_sigma_and_validation():
    assert split_cycle_sigma(10.0, 2.0) == pytest.approx(2.0 * 10.0 / 6.0)
    t1, t2 = half_cycle_durations(10.0, 2.0)
    assert t1 + t2 == pytest.approx(2 * math.pi / 10.0, rel=1e-15)
    with pytest.raises(ValueError, match='< omega / 2'):
        split_cycle_sigma(10.0, 5.0)
    with pytest.raises(ValueError, match='>= 0'):
        split_cycle_sigma(10.0, -1.0)
    with pytest.raises(ValueError, match='< omega / 2'):
        CpgParameters(frequency_hz=1.0, split_cycle_delta_rad_s=4.0)


@pytest.mark.parametrize('delta_frac', [0.1, 0.3])
def test_split_cycle_period_and_half_strokes(delta_frac):
    delta = delta_frac * OMEGA
    net = single((0.7, 0.0), bias=0.0, delta=delta)
    run(net, 1.0)      # on the cycle already; settle the switching state
    times, dirs = crossing_times(net, 1.2, lambda n: n.state[0, 1])
    up = times[dirs > 0]
    down = times[dirs < 0]
    periods = np.diff(up)
    assert np.allclose(periods, 2 * math.pi / OMEGA, rtol=1e-6, atol=0)
    t_pos, t_neg = half_cycle_durations(OMEGA, delta)
    # v > 0 from an upward to the next downward crossing.
    first = down[down > up[0]][0]
    assert first - up[0] == pytest.approx(t_pos, rel=1e-6)
    assert up[1] - first == pytest.approx(t_neg, rel=1e-6)
    assert t_pos == pytest.approx(math.pi / (OMEGA - delta))
    assert t_neg == pytest.approx(math.pi / (OMEGA + split_cycle_sigma(OMEGA, delta)))
