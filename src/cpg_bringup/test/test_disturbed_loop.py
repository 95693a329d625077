"""The in-process loop with disturbances: off is bit-for-bit the undisturbed flight, the
controller flies on what the sensors deliver, and the wind reaches the vehicle."""
import numpy as np

from cpg_bringup.closed_loop import ClosedLoop
from cpg_bringup.gains.flight_metrics import build_loop, load_scenario_data
from cpg_flight_sim.disturbances import Disturbances
from cpg_flight_sim.sensors import ChannelNoise, SensorParams
from cpg_flight_sim.wind import WindParams


def _loop(disturbances):
    base = build_loop(load_scenario_data())
    return ClosedLoop(scenario=base.scenario, settings=base.base_settings,
                      vehicle=base.sim.config, options=base.options,
                      disturbances=disturbances)


def test_off_is_the_undisturbed_flight_bit_for_bit():
    a = _loop(None).run(0.5)
    b = _loop(Disturbances()).run(0.5)
    for f in ('position_ned', 'velocity_body', 'euler', 'rates_body', 'aero_force_body'):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_controller_reads_the_delayed_measurement():
    """Zero noise, a 3-tick delay: at each tick the controller's state is the true one
    three ticks before (the first one before that)."""
    loop = _loop(Disturbances(sensors=SensorParams(delay_s=0.03)))
    truth = []
    for _ in range(8):
        truth.append(loop.sim.state)
        seen = loop.vehicle_state()
        want = truth[max(len(truth) - 4, 0)]
        assert np.allclose(seen.position_ned_m, want[0:3], rtol=0, atol=1e-12)
        assert np.allclose(seen.velocity_frd_m_s, want[3:6], rtol=0, atol=1e-12)
        loop.step_tick()


def test_noisy_sensors_and_wind_change_the_flight_reproducibly():
    d = Disturbances(wind=WindParams(turbulence='moderate', altitude_m=30.0, seed=2),
                     sensors=SensorParams(position=ChannelNoise(0.05), seed=1))
    a, b = _loop(d).run(0.5), _loop(d).run(0.5)
    still = _loop(None).run(0.5)
    assert np.array_equal(a.position_ned, b.position_ned)
    assert not np.allclose(a.position_ned[-1], still.position_ned[-1], atol=1e-3)
