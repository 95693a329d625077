"""The pattern layer (Section II.B) and the two split-cycle methods of Fig. 4."""
import math

import numpy as np
import pytest
from cpg_network_testing import crossing_times, run

from cpg_network.graph import CpgGraph, configuration_a
from cpg_network.hopf import half_cycle_durations
from cpg_network.network import CpgNetwork, CpgParameters, NetworkConfig
from cpg_network.pattern import (FourierPattern, IdentityPattern, SplitCyclePattern,
                                 pattern_from_mapping)

OMEGA = 2.0 * math.pi * 9.0
DELTA = 0.2 * OMEGA


def single(pattern=None, delta=0.0):
    g = CpgGraph(('right_flap',), (), name='single')
    p = CpgParameters(frequency_hz=9.0, split_cycle_delta_rad_s=delta,
                      amplitudes_rad={'right_flap': 0.8}, biases_rad={'right_flap': 0.05})
    return CpgNetwork(g, p, patterns={'right_flap': pattern} if pattern else None,
                      state=[[0.8, 0.0]])


def velocity(net):
    return net.outputs()[1][0]


@pytest.mark.parametrize('smooth', [True, False])
def test_both_split_cycle_methods_have_the_same_period_and_half_strokes(smooth):
    """Fig. 4: Eq. (3) frequency switching vs the pattern layer's phase warp.

    Half-strokes are measured the same way for both: between successive zero crossings
    of the commanded joint velocity (the stroke reversals), located by bisection.
    """
    t_pos, t_neg = half_cycle_durations(OMEGA, DELTA)
    results = []
    for net in (single(delta=DELTA), single(SplitCyclePattern.from_delta(OMEGA, DELTA, smooth))):
        run(net, 0.5)
        times, dirs = crossing_times(net, 0.8, velocity)
        # Velocity goes downward through 0 at the top (u = a + r): the v > 0 half starts.
        tops, bottoms = times[dirs < 0], times[dirs > 0]
        periods = np.diff(tops)
        assert np.allclose(periods, 2 * math.pi / OMEGA, rtol=1e-6, atol=0)
        b = bottoms[bottoms > tops[0]][0]
        results.append((b - tops[0], tops[1] - b))
        assert b - tops[0] == pytest.approx(t_pos, rel=1e-6)
        assert tops[1] - b == pytest.approx(t_neg, rel=1e-6)
    assert results[0] == pytest.approx(results[1], rel=1e-6)


def test_piecewise_warp_reproduces_the_eq3_waveform():
    a, b = single(delta=DELTA), single(SplitCyclePattern.from_delta(OMEGA, DELTA, smooth=False))
    _, pa, _ = run(a, 1.0)
    _, pb, _ = run(b, 1.0)
    assert np.max(np.abs(pa - pb)) < 1e-5   # RK4 phase error over 9 cycles: ~2e-6 rad


def test_smooth_warp_inverse_and_range():
    pat = SplitCyclePattern(0.7)
    theta = np.linspace(0, 2 * math.pi, 1001)
    psi, dpsi = pat.warp(theta)
    back = psi - pat.c * (1 - np.cos(psi))
    assert np.max(np.abs(wrapd(back - theta))) < 1e-12
    assert np.all(dpsi > 0)
    with pytest.raises(ValueError, match='first_half_fraction'):
        SplitCyclePattern(0.9)
    SplitCyclePattern(0.9, smooth=False)


def wrapd(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def test_identity_and_fourier_waveforms():
    theta = np.linspace(0, 2 * math.pi, 50)
    w, dw = IdentityPattern().waveform(theta)
    assert np.allclose(w, np.cos(theta)) and np.allclose(dw, -np.sin(theta))
    f = FourierPattern((0.1, 0.7, 0.2), (0.3,))
    w, dw = f.waveform(theta)
    assert np.allclose(w, 0.1 + 0.7 * np.cos(theta) + 0.2 * np.cos(2 * theta)
                       + 0.3 * np.sin(theta))
    eps = 1e-6
    assert np.allclose(dw, (f.waveform(theta + eps)[0] - f.waveform(theta - eps)[0]) / (2 * eps),
                       atol=1e-8)


def test_fourier_pattern_on_the_limit_cycle_gives_the_given_waveform():
    f = FourierPattern((0.0, 0.8), (0.0, 0.2))   # cos theta * 0.8 + sin 2 theta * 0.2
    net = single(f)
    ts, pos, _ = run(net, 0.5)
    theta = OMEGA * ts      # started at theta = 0 on the cycle (r = rho = 0.8)
    expect = 0.05 + 0.8 * (0.8 * np.cos(theta) + 0.2 * np.sin(2 * theta))
    assert np.max(np.abs(pos[:, 0] - expect)) < 1e-5   # RK4 phase error: ~2e-6 rad


def test_patterns_from_yaml_mapping():
    cfg = NetworkConfig.from_mapping({
        'graph': {'builtin': 'configuration_a'},
        'patterns': {'right_flap': 'identity',
                     'left_flap': {'type': 'split_cycle', 'omega_rad_s': OMEGA,
                                   'delta_rad_s': DELTA},
                     'left_pitch': {'type': 'fourier', 'cos': [0, 1], 'sin': [0, 0.1]}}})
    assert isinstance(cfg.patterns['left_flap'], SplitCyclePattern)
    fraction = cfg.patterns['left_flap'].first_half_fraction
    assert fraction == pytest.approx(OMEGA / (2 * (OMEGA - DELTA)))
    with pytest.raises(ValueError, match='unknown pattern type'):
        pattern_from_mapping({'type': 'square'})
    with pytest.raises(ValueError, match='unknown joints'):
        NetworkConfig.from_mapping({'patterns': {'tail': 'identity'}})
    assert cfg.graph.joints == configuration_a().joints


def test_network_split_cycle_common_switching_keeps_period():
    """In configuration A (6 coupled oscillators) with 'common' switching (default) the
    flap joints have Eq. (3)'s period and half-strokes; the network stays synchronized."""
    g = configuration_a()
    p = CpgParameters.defaults(g, split_cycle_delta_rad_s=DELTA)
    net = CpgNetwork(g, p, rng=np.random.default_rng(2))
    run(net, 2.5)
    times, dirs = crossing_times(net, 0.6, lambda n: n.outputs()[1][0])
    tops, bottoms = times[dirs < 0], times[dirs > 0]
    assert np.allclose(np.diff(tops), 2 * math.pi / OMEGA, rtol=1e-6, atol=0)
    t_pos, t_neg = half_cycle_durations(OMEGA, DELTA)
    b = bottoms[bottoms > tops[0]][0]
    assert b - tops[0] == pytest.approx(t_pos, rel=1e-6)
    assert np.max(np.abs(net.sync_errors())) < 1e-9


def test_scalar_path_equals_vectorized_waveform():
    theta = np.linspace(-7.0, 7.0, 301)
    for pat in (IdentityPattern(), SplitCyclePattern(0.62), SplitCyclePattern(0.3, smooth=False),
                FourierPattern((0.1, 0.7, 0.2), (0.3, -0.1))):
        w, dw = pat.waveform(theta)
        ws = np.array([pat.scalar(float(t)) for t in theta])
        assert np.allclose(ws[:, 0], w, atol=1e-12) and np.allclose(ws[:, 1], dw, atol=1e-12)
