"""Sensor models (white noise, bias, bias walk, delay) and vehicle variation factors."""
import math

import numpy as np
import pytest

from cpg_flight_sim.aero import aero_wrench_numpy, ModelData
from cpg_flight_sim.bench import flap
from cpg_flight_sim.params import load_vehicle_config
from cpg_flight_sim.sensors import ChannelNoise, SensorModel, SensorParams
from cpg_flight_sim.simulator import state_from_initial
from cpg_flight_sim.variation import apply_factors, FACTORS, sample_factors

X0 = state_from_initial(load_vehicle_config().initial_state)


def _run(params, n, period=0.01, x=X0):
    m = SensorModel(params, period)
    return np.array([m.sample(x, np.zeros(3))[0] for _ in range(n)]), m


def test_off_by_default():
    assert not SensorParams().enabled
    assert SensorParams(delay_s=0.01).enabled


def test_white_noise_and_bias():
    y, m = _run(SensorParams(position=ChannelNoise(white_std=0.05, bias_std=0.2), seed=4),
                20000)
    err = y[:, 0:3] - X0[0:3]
    bias = err.mean(axis=0)
    assert np.allclose(err.std(axis=0), 0.05, rtol=0.03)          # 1/sqrt(2 x 20000) = 0.5 %
    assert np.all(np.abs(bias - m.bias[0]) < 4 * 0.05 / math.sqrt(20000))
    assert np.array_equal(y[:, 3:], np.tile(X0[3:], (20000, 1)))   # other channels off


def test_bias_walk_grows_as_sqrt_time():
    walk, T = 0.02, 0.01
    y, _ = _run(SensorParams(gyro=ChannelNoise(walk_std_per_sqrt_s=walk)), 20000, T)
    steps = np.diff(y[:, 10:13] - X0[10:13], axis=0)
    assert np.allclose(steps.std(axis=0), walk * math.sqrt(T), rtol=0.03)


def test_attitude_noise_is_a_small_body_rotation():
    s = math.radians(1.0)
    y, _ = _run(SensorParams(attitude=ChannelNoise(white_std=s)), 5000)
    q0 = X0[6:10]
    dots = np.abs(y[:, 6:10] @ q0)
    angles = 2.0 * np.arccos(np.clip(dots, -1, 1))
    assert np.allclose(np.linalg.norm(y[:, 6:10], axis=1), 1.0)
    assert math.sqrt(np.mean(angles ** 2)) == pytest.approx(math.sqrt(3) * s, rel=0.05)


def test_delay_delivers_the_sample_taken_earlier():
    m = SensorModel(SensorParams(delay_s=0.03), 0.01)
    xs = [X0 + np.r_[np.full(6, k), np.zeros(4), np.full(3, k)] for k in range(8)]
    out = [m.sample(x)[0] for x in xs]
    for i in range(8):
        assert np.array_equal(out[i], xs[max(i - 3, 0)])
    with pytest.raises(ValueError, match='whole number'):
        SensorModel(SensorParams(delay_s=0.025), 0.01)


def test_seeded_and_channels_independent():
    a, _ = _run(SensorParams(position=ChannelNoise(0.1), seed=3), 50)
    b, _ = _run(SensorParams(position=ChannelNoise(0.1), seed=3,
                             velocity=ChannelNoise(0.3, 0.1, 0.1)), 50)
    c, _ = _run(SensorParams(position=ChannelNoise(0.1), seed=4), 50)
    assert np.array_equal(a[:, 0:3], b[:, 0:3])
    assert not np.allclose(a[:, 0:3], c[:, 0:3])


@pytest.mark.parametrize('bad', [dict(position=ChannelNoise(-1.0)),
                                 dict(gyro=ChannelNoise(math.nan)), dict(delay_s=2.0)])
def test_invalid_sensor_parameters_refused(bad):
    with pytest.raises(ValueError):
        SensorParams(**bad)


def test_unit_factors_leave_the_vehicle_alone():
    cfg = load_vehicle_config()
    assert apply_factors(cfg, {n: 1.0 for n in FACTORS}) is cfg


def test_factors_scale_their_quantities():
    cfg = load_vehicle_config()
    v = apply_factors(cfg, {'mass': 1.1, 'inertia': 0.9, 'span': 1.05, 'root_offset': 1.2})
    assert v.vehicle.mass_kg == pytest.approx(1.1 * cfg.vehicle.mass_kg)
    assert np.allclose(v.vehicle.inertia, 0.9 * cfg.vehicle.inertia)
    assert v.vehicle.wing.span_m == pytest.approx(1.05 * cfg.vehicle.wing.span_m)
    assert np.allclose(v.vehicle.wing.root_offset_m,
                       1.2 * np.array(cfg.vehicle.wing.root_offset_m))


def test_aero_coefficient_factors_scale_the_wrench():
    """With rotational lift off, C_L, C_D (the reversed-flow cubics included) and c_m0 scaled
    by k scale every element's force and moment, so the wrench, by k."""
    from dataclasses import replace
    cfg = load_vehicle_config()
    vp = cfg.vehicle
    cfg = cfg.replace(vehicle=replace(vp, aero=replace(vp.aero, rotational_lift=False)))
    k = 1.13
    v = apply_factors(cfg, {'lift': k, 'drag': k, 'pitch_moment': k})
    pos, vel = flap(np.array([0.013, 0.041]))
    for p, r in zip(pos, vel):
        j, jr = np.concatenate([p, [0, 0]]), np.concatenate([r, [0, 0]])
        F0, M0 = aero_wrench_numpy([4.0, 0.3, 1.0], [0.2, -0.1, 0.3], j, jr,
                                   ModelData.from_params(cfg.vehicle))
        F1, M1 = aero_wrench_numpy([4.0, 0.3, 1.0], [0.2, -0.1, 0.3], j, jr,
                                   ModelData.from_params(v.vehicle))
        assert np.allclose(F1, k * F0, rtol=1e-12, atol=1e-15)
        assert np.allclose(M1, k * M0, rtol=1e-12, atol=1e-15)


def test_sampled_factors():
    a = sample_factors(np.random.default_rng(9), 0.1)
    b = sample_factors(np.random.default_rng(9), 0.1, names=('mass',))
    assert all(0.9 <= f <= 1.1 for f in a.values()) and set(a) == set(FACTORS)
    assert b['mass'] == a['mass'] and all(b[n] == 1.0 for n in FACTORS if n != 'mass')
    with pytest.raises(ValueError):
        sample_factors(np.random.default_rng(0), 0.1, names=('wingspan',))
