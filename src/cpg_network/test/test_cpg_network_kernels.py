"""The compiled CPG integration against the numpy reference, and `run` against step-by-step."""
import math

import numpy as np
import pytest

from cpg_network.graph import configuration_a, two_segment_wing
from cpg_network.network import CpgNetwork, CpgParameters

D = math.radians
G = configuration_a()
LL, P = ('right_lead_lag', 'right_flap'), ('right_pitch', 'right_flap')


def _law(p, k, rng):
    """A parameter set per control tick that exercises every branch: offsets and amplitudes
    moving within the beat (the synchronized ramp), bias changes (the decaying offset), a
    glide (the rest floor) and back."""
    gliding = 60 <= k < 110
    return p.updated(
        sigma=-1.0 if gliding else 1.0,
        phase_offsets_rad={LL: p.phase_offsets_rad[LL] + D(25.0) * math.sin(0.7 * k),
                           P: p.phase_offsets_rad[P] + D(10.0) * rng.uniform(-1, 1)},
        amplitudes_rad={'right_lead_lag': D(15.0 + 5.0 * math.sin(0.3 * k))},
        biases_rad={'left_pitch': D(3.0 * rng.uniform(-1, 1))})


@pytest.mark.parametrize('delta, switching, ramp_s', [
    (0.0, 'common', 0.01), (0.2, 'common', 0.01), (0.2, 'own', 0.0), (0.0, 'common', 0.0)])
def test_compiled_matches_the_numpy_reference_to_round_off(delta, switching, ramp_s):
    base = CpgParameters.defaults(G).updated(
        synchronized_ramp_s=ramp_s, convergence_rate=30.0,
        split_cycle_delta_rad_s=delta * 2 * math.pi * 9.0)
    nets = [CpgNetwork(G, base, split_cycle_switching=switching, backend=b)
            for b in ('compiled', 'numpy')]
    rngs = [np.random.default_rng(3), np.random.default_rng(3)]
    worst_pos = worst_vel = 0.0
    scale_vel = 1.0
    for k in range(200):
        out = []
        for net, rng in zip(nets, rngs):
            net.set_parameters(_law(base, k, rng))
            out.append(net.run(10, 0.001))
        (pc, vc), (pn, vn) = out
        worst_pos = max(worst_pos, float(np.max(np.abs(pc - pn))))
        worst_vel = max(worst_vel, float(np.max(np.abs(vc - vn))))
        scale_vel = max(scale_vel, float(np.max(np.abs(vn))))
    assert nets[0].t == nets[1].t
    # Round-off, grown over 2 s of a stiff (k = 50, lambda = 30) network.
    assert worst_pos < 1e-9
    assert worst_vel < 1e-9 * scale_vel
    np.testing.assert_allclose(nets[0].sync_errors(), nets[1].sync_errors(), atol=1e-9)


def test_run_is_outputs_and_step_in_turn_bitwise():
    base = CpgParameters.defaults(G).updated(synchronized_ramp_s=0.01,
                                             split_cycle_delta_rad_s=0.2 * 2 * math.pi * 9.0)
    a, b = CpgNetwork(G, base), CpgNetwork(G, base)
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    for k in range(120):
        a.set_parameters(_law(base, k, rng_a))
        b.set_parameters(_law(base, k, rng_b))
        pos, vel = a.run(10, 0.001)
        for i in range(10):
            p, v = b.outputs()
            assert np.array_equal(p, pos[i]) and np.array_equal(v, vel[i])
            b.step(0.001)
        p, v = b.outputs()
        assert np.array_equal(p, pos[10]) and np.array_equal(v, vel[10])
    assert a.t == b.t
    assert np.array_equal(a.state, b.state)


def test_the_last_row_is_the_period_end_under_the_old_parameters():
    """Position continuous across the next command, velocity its left limit."""
    base = CpgParameters.defaults(G)
    net = CpgNetwork(G, base)
    pos, vel = net.run(10, 0.001)
    net.set_parameters(base.updated(frequency_hz=12.0))
    p1, v1 = net.outputs()
    np.testing.assert_array_equal(pos[10], p1)
    assert np.max(np.abs(v1 - vel[10])) > 1e-3     # a frequency change changes the rate


def test_a_pattern_layer_runs_the_reference_path():
    from cpg_network.pattern import SplitCyclePattern
    g = two_segment_wing()
    net = CpgNetwork(g, patterns={'right_flap': SplitCyclePattern(0.3)})
    ref = CpgNetwork(g, patterns={'right_flap': SplitCyclePattern(0.3)}, backend='numpy')
    pos, _ = net.run(20, 0.001)
    pr, _ = ref.run(20, 0.001)
    np.testing.assert_array_equal(pos, pr)
