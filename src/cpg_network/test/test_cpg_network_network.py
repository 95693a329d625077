"""The coupled network of Eq. (2): locking, synchronization errors, sigma switch, continuity."""
import math

import numpy as np
import pytest
from cpg_network_testing import fundamental, run, wrap

from cpg_network.graph import configuration_a, two_segment_wing
from cpg_network.network import (REST_RADIUS_FRACTION, CpgNetwork, CpgParameters,
                                 NetworkConfig, check_step_size, from_flat, to_flat)
from cpg_network.pattern import FourierPattern, SplitCyclePattern

D = math.radians
G = configuration_a()


def laplacian_mu2(graph):
    n = len(graph.joints)
    lap = np.zeros((n, n))
    for e in graph.edges:
        i, j = graph.index(e.i), graph.index(e.j)
        lap[i, i] += 1.0
        lap[i, j] -= 1.0
    ev = np.sort(np.linalg.eigvals(lap).real)
    return ev[1]


def test_table1_defaults():
    p = CpgParameters.defaults(G)
    assert p.amplitudes_rad['right_flap'] == pytest.approx(D(50))
    assert p.amplitudes_rad['left_pitch'] == pytest.approx(D(30))
    assert p.amplitudes_rad['right_lead_lag'] == pytest.approx(D(15))
    assert p.biases_rad['right_lead_lag'] == p.biases_rad['left_lead_lag'] == pytest.approx(D(-5))
    assert p.biases_rad['right_flap'] == p.biases_rad['right_pitch'] == 0.0
    assert (p.coupling_gain, p.convergence_rate, p.sigma) == (50.0, 10.0, 1.0)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_locks_to_rho_bias_omega_and_offsets_from_random_states(seed):
    net = CpgNetwork(G, rng=np.random.default_rng(seed))
    p = net.parameters
    omega = p.omega_rad_s
    run(net, 3.0)
    ts, pos, _ = run(net, 2.0)
    phase = {}
    for n, j in enumerate(G.joints):
        mean, amp, ph = fundamental(ts, pos[:, n], omega)
        rho, a = p.amplitudes_rad[j], p.biases_rad[j]
        assert amp == pytest.approx(rho, rel=0.01), j
        assert abs(mean - a) < 0.01 * rho, j
        assert np.ptp(pos[:, n]) / 2 == pytest.approx(rho, rel=0.01), j
        # Frequency from upward crossings of u - a, interpolated.
        y = pos[:, n] - a
        k = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
        tc = ts[k] - y[k] * (ts[k + 1] - ts[k]) / (y[k + 1] - y[k])
        assert (len(tc) - 1) / (tc[-1] - tc[0]) == pytest.approx(p.frequency_hz, rel=0.01), j
        phase[j] = ph
    # Lags measured from the output signals (phase of the fundamental).
    for (i, j), delta in p.phase_offsets_rad.items():
        assert abs(math.degrees(wrap(phase[i] - phase[j] - delta))) < 1.0, (i, j)
    # Eq. (19): Delta_32 = Delta_31 - Delta_21 appears between pitch and lead-lag.
    d32 = (p.phase_offsets_rad[('right_lead_lag', 'right_flap')]
           - p.phase_offsets_rad[('right_pitch', 'right_flap')])
    assert abs(math.degrees(wrap(phase['right_lead_lag'] - phase['right_pitch'] - d32))) < 1.0


def test_sync_errors_decay_exponentially_at_the_predicted_rate():
    """Rate k mu_2 (mu_2: second Laplacian eigenvalue), the tangential transverse mode.

    In the rotated, scaled coordinates z_i = R(-phi_i) x_i / rho_i the network is
    z' = f(z) - k (L x I) z; transverse modes decay at k mu (phase) and k mu + 2 lambda
    (radius), so the slowest is k mu_2.
    """
    net = CpgNetwork(G, rng=np.random.default_rng(5))
    h = 1e-3
    errs, raw = [], []
    for _ in range(2000):
        errs.append(net.sync_error_norms().max())
        raw.append(np.abs(net.sync_errors()).max())
        net.step(h)
    t = np.arange(2000) * h
    errs = np.array(errs)
    assert np.all(np.array(raw) <= errs + 1e-15)
    sel = (errs < 1e-4) & (errs > 1e-10)
    assert sel.sum() > 300
    rate = -np.polyfit(t[sel], np.log(errs[sel]), 1)[0]
    predicted = net.parameters.coupling_gain * laplacian_mu2(G)
    assert rate == pytest.approx(predicted, rel=0.02)
    assert errs[-1] < 1e-12


def test_sync_errors_stay_within_0p2_deg_during_slow_offset_ramp():
    """Delta_32 (Eq. 19) ramped by -20 deg over 4 s, updated at 100 Hz as the controller does."""
    net = CpgNetwork(G, rng=np.random.default_rng(7))
    run(net, 3.0)
    h, worst = 1e-3, 0.0
    p = net.parameters
    for k in range(4000):
        if k % 10 == 0:
            d32 = -math.pi - D(5.0) * k * h
            p = p.updated(phase_offsets_rad={
                ('right_lead_lag', 'right_flap'): D(90) + d32,
                ('left_lead_lag', 'left_flap'): D(90) + d32})
            net.set_parameters(p)
        worst = max(worst, np.abs(net.sync_errors()).max())
        net.step(h)
    assert math.degrees(worst) < 0.2
    # The lag followed the ramp.
    ts, pos, _ = run(net, 1.0)
    om = p.omega_rad_s
    ph = {j: fundamental(ts, pos[:, n], om)[2] for n, j in enumerate(G.joints)}
    assert math.degrees(wrap(ph['right_lead_lag'] - ph['right_pitch'] + math.pi + D(20))) == \
        pytest.approx(0.0, abs=0.5)


def test_sigma_switch_glides_at_bias_and_restores_flapping_continuously():
    net = CpgNetwork(G, rng=np.random.default_rng(3))
    run(net, 2.0)
    p = net.parameters
    h = 1e-3
    pieces = []

    def switch(sigma):
        before = net.outputs()[0]
        net.set_parameters(p.updated(sigma=sigma))
        assert np.array_equal(before, net.outputs()[0])   # no jump at the switch

    switch(-1.0)
    ts, pos, vel = run(net, 2.5, h)
    pieces.append((pos, vel))
    a = np.array([p.biases_rad[j] for j in G.joints])
    rho = np.array([p.amplitudes_rad[j] for j in G.joints])
    # At rest on the floor: within REST_RADIUS_FRACTION rho of the bias, turning at omega.
    floor = REST_RADIUS_FRACTION * rho
    assert np.all(np.abs(pos[-1] - a) <= floor * 1.001)
    assert np.all(np.abs(vel[-1]) <= p.omega_rad_s * floor * 1.01)
    switch(1.0)
    ts, pos, vel = run(net, 5.0, h)
    pieces.append((pos, vel))
    ts2, pos2, _ = run(net, 1.0, h)
    for n in range(len(G.joints)):
        _, amp, _ = fundamental(ts2, pos2[:, n], p.omega_rad_s)
        assert amp == pytest.approx(rho[n], rel=0.01)
    for pos, vel in pieces:
        jumps = np.abs(np.diff(pos, axis=0))
        assert np.all(jumps <= np.abs(vel).max(axis=0) * h * 1.05 + 1e-12)


def random_change(p, rng):
    j = G.joints[rng.integers(len(G.joints))]
    key = G.offset_keys[rng.integers(len(G.offset_keys))]
    kind = rng.integers(7)
    if kind == 0:
        return p.updated(biases_rad={j: D(rng.uniform(-20, 20))})
    if kind == 1:
        return p.updated(amplitudes_rad={j: D(rng.uniform(5, 60))})
    if kind == 2:
        return p.updated(frequency_hz=rng.uniform(4, 12))
    if kind == 3:
        return p.updated(phase_offsets_rad={key: D(rng.uniform(-180, 180))})
    if kind == 4:
        return p.updated(coupling_gain=rng.uniform(0, 80), convergence_rate=rng.uniform(1, 20))
    if kind == 5:
        return p.updated(split_cycle_delta_rad_s=rng.uniform(0, 0.3) * p.omega_rad_s)
    return p.updated(sigma=float(rng.choice([-1.0, 1.0])))


def test_parameter_changes_keep_commands_continuous():
    patterns = {'left_pitch': SplitCyclePattern(0.6),
                'left_lead_lag': FourierPattern((0.0, 0.9), (0.0, 0.1))}
    net = CpgNetwork(G, patterns=patterns, rng=np.random.default_rng(11))
    rng = np.random.default_rng(12)
    run(net, 1.0)
    h = 1e-3
    prev_pos = None
    slack, lift = 1e-9, 0.0
    for k in range(3000):
        if k % 37 == 0:
            before, _ = net.outputs()
            old_rho = np.array([net.parameters.amplitudes_rad[j] for j in G.joints])
            net.set_parameters(random_change(net.parameters, rng))
            after, _ = net.outputs()
            assert np.allclose(before, after, atol=1e-12, rtol=0), k
            # The one discrete move: gliding, a larger rho lifts the rest floor under the
            # state (by REST_RADIUS_FRACTION of the change) at the next step.
            rho = np.array([net.parameters.amplitudes_rad[j] for j in G.joints])
            glide = net.parameters.sigma <= 0.0
            lift = REST_RADIUS_FRACTION * np.maximum(rho - old_rho, 0.0) if glide else 0.0
        pos, vel = net.outputs()
        if net.parameters.sigma <= 0.0:
            # On the rest floor the motion is the projection's: resolved to 1 % of the floor.
            rho = np.array([net.parameters.amplitudes_rad[j] for j in G.joints])
            slack = slack + 1e-2 * REST_RADIUS_FRACTION * rho
        if prev_pos is not None:
            vmax = np.maximum(np.abs(vel), np.abs(prev_vel))
            assert np.all(np.abs(pos - prev_pos) <= 2.0 * vmax * h + slack), k
        prev_pos, prev_vel = pos, vel
        slack, lift = 1e-9 + lift, 0.0       # the lift shows over the coming step
        net.step(h)


def test_bias_change_moves_the_mean_without_a_jump():
    net = CpgNetwork(G, rng=np.random.default_rng(4))
    run(net, 2.0)
    p = net.parameters.updated(biases_rad={'right_flap': D(10), 'right_pitch': D(-7)})
    before = net.outputs()[0]
    net.set_parameters(p)
    assert np.allclose(net.outputs()[0], before, atol=1e-15)
    run(net, 2.0)
    ts, pos, _ = run(net, 1.0)
    for n, j in enumerate(G.joints):
        mean, amp, _ = fundamental(ts, pos[:, n], p.omega_rad_s)
        assert mean == pytest.approx(p.biases_rad[j], abs=1e-3 * p.amplitudes_rad[j])
        assert amp == pytest.approx(p.amplitudes_rad[j], rel=1e-3)


def test_velocity_is_the_exact_time_derivative():
    patterns = {'right_pitch': SplitCyclePattern(0.6), 'left_flap': SplitCyclePattern(0.35),
                'left_lead_lag': FourierPattern((0.1, 0.8), (0.2, 0.05))}
    net = CpgNetwork(G, patterns=patterns, rng=np.random.default_rng(9))
    run(net, 0.3)
    h = 1e-6
    for _ in range(20):
        p0, v0 = net.outputs()
        c = net.copy()
        c.step(h)
        p1, v1 = c.outputs()
        assert np.allclose((p1 - p0) / h, 0.5 * (v0 + v1), rtol=1e-5, atol=1e-6)
        net.step(7e-3)


@pytest.mark.parametrize('change, message', [
    (dict(frequency_hz=float('nan')), 'frequency_hz'),
    (dict(frequency_hz=0.0), 'omega must be > 0'),
    (dict(frequency_hz=-2.0), 'omega must be > 0'),
    (dict(sigma=float('inf')), 'sigma'),
    (dict(coupling_gain=-1.0), 'k = -1.0'),
    (dict(convergence_rate=-1.0), 'lambda'),
    (dict(convergence_rate=0.0), 'lambda'),
    (dict(amplitudes_rad={'right_flap': 0.0}), 'rho must be > 0'),
    (dict(amplitudes_rad={'right_flap': -0.1}), 'rho must be > 0'),
    (dict(biases_rad={'right_flap': float('nan')}), 'bias of right_flap'),
    (dict(amplitudes_rad={'tail': 0.3}), "unknown joints \\['tail'\\]"),
    (dict(phase_offsets_rad={('right_pitch', 'left_pitch'): 0.1}), 'not an edge'),
    (dict(phase_offsets_rad={('right_pitch', 'right_flap'): float('nan')}), 'finite'),
    (dict(split_cycle_delta_rad_s=40.0), 'omega / 2'),
    (dict(synchronized_ramp_s=-0.01), 'synchronized_ramp_s'),
    (dict(synchronized_ramp_s=11.0), 'synchronized_ramp_s'),
])
def test_invalid_parameters_are_refused_and_change_nothing(change, message):
    net = CpgNetwork(G, rng=np.random.default_rng(1))
    run(net, 0.1)
    state, params, t = net.state, net.parameters, net.t
    with pytest.raises(ValueError, match=message):
        net.set_parameters(net.parameters.updated(**change))
    assert np.array_equal(net.state, state) and net.parameters is params and net.t == t


def test_missing_joint_is_refused():
    p = CpgParameters(amplitudes_rad={'right_flap': 1.0}, biases_rad={'right_flap': 0.0})
    with pytest.raises(ValueError, match='missing for joints'):
        CpgNetwork(G, p)


def test_flat_names_round_trip_and_two_segment_graph():
    g = two_segment_wing()
    p = CpgParameters.defaults(g)
    flat = to_flat(p, g)
    assert 'amplitude_deg.right_wing_fold' in flat
    assert 'phase_offset_deg.right_pitch.right_flap' in flat
    flat['phase_offset_deg.right_pitch.right_flap'] = 80.0
    q = from_flat(flat, g, p)
    assert q.phase_offsets_rad[('right_pitch', 'right_flap')] == pytest.approx(D(80))
    net = NetworkConfig(g).make_network(q, rng=np.random.default_rng(0))
    run(net, 0.2)
    assert net.outputs()[0].shape == (8,)


def test_initial_state_from_generator_is_reproducible():
    a = CpgNetwork(G, rng=np.random.default_rng(42)).state
    b = CpgNetwork(G, rng=np.random.default_rng(42)).state
    assert np.array_equal(a, b)
    s = np.ones((6, 2)) * 0.1
    assert np.array_equal(CpgNetwork(G, state=s).state, s)


@pytest.mark.filterwarnings('ignore:overflow:RuntimeWarning')
@pytest.mark.filterwarnings('ignore:invalid value:RuntimeWarning')
def test_step_size_check_and_failed_step_keeps_the_state():
    p = CpgParameters.defaults(G)
    check_step_size(p, G, 1e-3)
    with pytest.raises(ValueError, match='steps per cycle'):
        check_step_size(p.updated(frequency_hz=100.0), G, 1e-3)
    with pytest.raises(ValueError, match='too stiff'):
        check_step_size(p.updated(coupling_gain=500.0), G, 1e-3)
    net = CpgNetwork(G, p.updated(coupling_gain=5000.0), rng=np.random.default_rng(0))
    state = net.state
    with pytest.raises(FloatingPointError):
        for _ in range(200):
            state = net.state
            net.step(1e-3)
    assert np.all(np.isfinite(net.state)) and np.array_equal(net.state, state)


def test_bias_change_leaves_the_oscillators_and_their_synchronization_untouched():
    """A bias jump goes into the output offset b (b' = -lambda b): the oscillator states of
    two networks, one with the change, stay identical, and the outputs differ by exactly
    (a - a') exp(-lambda t)."""
    net = CpgNetwork(G, rng=np.random.default_rng(5))
    run(net, 0.5)
    ref = net.copy()
    p = net.parameters
    jump = {'right_flap': D(12), 'left_lead_lag': D(-30)}
    net.set_parameters(p.updated(biases_rad={j: p.biases_rad[j] + d for j, d in jump.items()}))
    lam, h = p.convergence_rate, 1e-3
    for k in range(400):
        assert np.array_equal(net.state, ref.state)
        assert np.array_equal(net.sync_errors(), ref.sync_errors())
        diff = net.outputs()[0] - ref.outputs()[0]
        for n, j in enumerate(G.joints):
            expect = jump.get(j, 0.0) * (1.0 - math.exp(-lam * k * h))
            assert diff[n] == pytest.approx(expect, abs=1e-12), (k, j)
        net.step(h)
        ref.step(h)


def test_default_start_follows_the_first_parameters():
    """Built with the default state, the first set_parameters before any step starts the
    network on the new parameters' cycle: at rest at the biases if they glide, on the
    synchronized cycle of the new amplitudes and offsets if they flap. An explicit or
    random start is kept, and after the first step the usual continuity applies."""
    p = CpgParameters.defaults(G)
    glide = p.updated(sigma=-1.0, biases_rad={'right_lead_lag': D(16), 'left_lead_lag': D(16)})
    net = CpgNetwork(G)
    net.set_parameters(glide)
    a = np.array([glide.biases_rad[j] for j in G.joints])
    assert np.array_equal(net.outputs()[0], a)
    assert np.all(net.sync_errors() == 0.0)
    flap = p.updated(amplitudes_rad={'right_pitch': D(20)},
                     phase_offsets_rad={('right_pitch', 'right_flap'): D(-60)})
    net = CpgNetwork(G)
    net.set_parameters(flap)
    assert np.hypot(*net.state[G.index('right_pitch')]) == pytest.approx(D(20), rel=1e-12)
    assert np.max(np.abs(net.sync_errors())) < 1e-12
    start = CpgNetwork(G).state
    given = CpgNetwork(G, state=start)
    given.set_parameters(glide)
    assert np.array_equal(given.state, start)
    net = CpgNetwork(G)
    net.step(1e-3)
    before = net.outputs()[0]
    net.set_parameters(glide)
    assert np.allclose(net.outputs()[0], before, atol=1e-15, rtol=0)


# -- the synchronized ramp (synchronized_ramp_s > 0, beyond the paper) ------------------
LL = ('right_lead_lag', 'right_flap')


def _ramping(ramp_s, settle_s, **changes):
    """Configuration A started on the cycle of its defaults with `synchronized_ramp_s` =
    ramp_s (and `changes`), run for settle_s: (network, its parameters)."""
    net = CpgNetwork(G)
    p = net.parameters.updated(synchronized_ramp_s=ramp_s, **changes)
    net.set_parameters(p)
    run(net, settle_s)
    return net, p


def _wingbeat_law(ramp_s, ticks=200, delta=0.0):
    """Eq. 19 as the flight moves it: Delta_32 swinging +-25 deg within each beat and the
    lead-lag amplitude +-5 deg, a new command every 10 ms; the largest |sync error| [rad]."""
    net, p = _ramping(ramp_s, 0.2, split_cycle_delta_rad_s=delta)
    offs, amps = dict(p.phase_offsets_rad), dict(p.amplitudes_rad)
    worst = 0.0
    for tick in range(ticks):
        phase = 2 * math.pi * 9.0 * tick * 0.01
        net.set_parameters(p.updated(
            phase_offsets_rad={LL: offs[LL] + D(25) * math.sin(phase)},
            amplitudes_rad={'right_lead_lag': amps['right_lead_lag'] + D(5) * math.sin(phase / 3)}))
        for _ in range(10):
            net.step(1e-3)
            worst = max(worst, np.abs(net.sync_errors()).max())
    return worst


@pytest.mark.parametrize('delta', [0.0, 8.0])
def test_synchronized_ramp_keeps_the_network_synchronized_however_fast_the_pattern_moves(delta):
    """The synchronized cycle of the moving offsets and amplitudes is an exact solution
    with the ramp (module doc), with or without the split cycle; Eq. (2) lags degrees."""
    assert _wingbeat_law(0.01, delta=delta) < 1e-12
    assert math.degrees(_wingbeat_law(0.0, delta=delta)) > 2.0


def test_synchronized_ramp_reaches_the_command_linearly_over_its_time():
    net, p = _ramping(0.02, 0.1)
    before = net.offsets_in_force[G.edge_index(*LL)]
    rho0 = net.amplitudes_in_force[G.index('right_lead_lag')]
    net.set_parameters(p.updated(phase_offsets_rad={LL: before + 0.4},
                                 amplitudes_rad={'right_lead_lag': rho0 + 0.1}))
    assert net.parameters.phase_offsets_rad[LL] == pytest.approx(before + 0.4)
    run(net, 0.01)                                   # half way
    edge, k = G.edge_index(*LL), G.index('right_lead_lag')
    assert wrap(net.offsets_in_force[edge] - before) == pytest.approx(0.2, abs=1e-12)
    assert net.amplitudes_in_force[k] == pytest.approx(rho0 + 0.05, abs=1e-12)
    run(net, 0.01)                                   # there, and the oscillator with it
    assert wrap(net.offsets_in_force[edge] - before) == pytest.approx(0.4, abs=1e-12)
    assert net.amplitudes_in_force[k] == pytest.approx(rho0 + 0.1, abs=1e-12)
    assert np.hypot(*net.state[k]) == pytest.approx(rho0 + 0.1, rel=1e-6)
    assert np.abs(net.sync_errors()).max() < 1e-12


def test_synchronized_ramp_ends_where_eq2_settles():
    """Two paths to a new pattern: Eq. (2) pulled by the coupling for 2 s, and the ramp.
    The zero-mean gauge of the ramp's potentials puts the joints where the coupled
    network settles (its mean phase does not feel the offsets): 0.55 deg apart, where
    keeping the right flap fixed would be the whole mean shift, 1.9 deg, off."""
    change = {('right_lead_lag', 'right_flap'): -math.pi / 2 + 0.5,
              ('left_pitch', 'left_flap'): math.pi / 2 - 0.3}
    states = []
    for ramp in (0.0, 0.01):
        net, p = _ramping(ramp, 0.2)
        net.set_parameters(p.updated(phase_offsets_rad=change,
                                     amplitudes_rad={'right_lead_lag': 0.3}))
        run(net, 2.0)
        states.append(net.state)
    phases = [np.arctan2(x[:, 1], x[:, 0]) for x in states]
    gap = np.degrees(wrap(phases[0] - phases[1]))
    assert np.ptp(gap) < 1e-6                        # the same pattern, ...
    mean_shift = math.degrees((0.5 - 0.3) / len(G.joints))
    assert abs(gap[0]) < 0.4 * mean_shift              # ... nearly the same common phase
    assert np.allclose(np.hypot(*states[0].T), np.hypot(*states[1].T), rtol=1e-6)


def test_velocity_is_the_derivative_during_a_synchronized_ramp():
    net, p = _ramping(0.02, 0.1)
    net.set_parameters(p.updated(phase_offsets_rad={LL: -math.pi / 2 + 0.6},
                                 amplitudes_rad={'right_lead_lag': D(20)}))
    h = 1e-4
    ts, pos, vel = run(net, 0.015, h=h)
    central = (pos[2:] - pos[:-2]) / (2 * h)
    assert np.abs(central - vel[1:-1]).max() < 1e-4 * np.abs(vel).max()


def test_a_copy_ramps_on_its_own():
    """A ramp updates the coupling in place: a copy made in the middle of one must not
    share it, so that both go on as one network alone would."""
    net, p = _ramping(0.02, 0.05)
    net.set_parameters(p.updated(phase_offsets_rad={LL: -math.pi / 2 + 0.5},
                                 amplitudes_rad={'right_lead_lag': D(20)}))
    run(net, 0.005)
    twin = net.copy()
    run(net, 0.03)                                   # to the end of the ramp and past it
    run(twin, 0.03)
    assert np.array_equal(twin.state, net.state)
    assert np.array_equal(twin.offsets_in_force, net.offsets_in_force)


def test_an_offset_that_wraps_past_pi_is_a_small_change():
    """Delta from +179 to -179 deg is a 2-deg change: the ramp turns that joint by 5/6 of
    it and the others by -1/6 (zero mean), not the whole pattern by 2 pi / N."""
    net, p = _ramping(0.01, 0.05, phase_offsets_rad={LL: D(179.0)})
    net.set_parameters(p.updated(phase_offsets_rad={LL: D(-179.0)}))
    run(net, 0.01)
    free, _ = _ramping(0.01, 0.06, phase_offsets_rad={LL: D(179.0)})   # without the change
    turned = np.degrees(wrap(np.arctan2(net.state[:, 1], net.state[:, 0])
                             - np.arctan2(free.state[:, 1], free.state[:, 0])))
    k = G.index('right_lead_lag')
    expected = np.full(len(G.joints), -2.0 / 6.0)
    expected[k] = 2.0 * 5.0 / 6.0
    assert np.allclose(turned, expected, atol=1e-9)
    assert np.abs(net.sync_errors()).max() < 1e-12
