"""The simulator node's wind and sensor parameters: ENU at the edge, NED inside; invalid
values refused with a reason a person can act on; off by default."""
import math

import pytest
import rclpy
from rclpy.parameter import Parameter

from cpg_flight_sim.disturbances import DEFAULTS, Disturbances
from cpg_flight_sim.node import FlightSimNode


def test_parameters_map_enu_to_ned_and_default_to_off():
    assert not Disturbances.from_parameters({}).enabled
    d = Disturbances.from_parameters({'wind_steady_enu_m_s': [1.0, 2.0, 3.0],
                                      'wind_gusts': [1.0, 0.5, 0.1, 0.2, 0.3],
                                      'wind_turbulence_heading_deg': 90.0,
                                      'sensor_gyro_walk_rad_s_per_sqrt_s': 0.01})
    assert d.wind.steady_ned_m_s == (2.0, 1.0, -3.0)
    g = d.wind.gusts[0]
    assert (g.start_s, g.duration_s, g.amplitude_ned_m_s) == (1.0, 0.5, (0.2, 0.1, -0.3))
    assert d.wind.heading_rad == pytest.approx(math.pi / 2)
    assert d.sensors.gyro.walk_std_per_sqrt_s == 0.01 and d.sensors.enabled


@pytest.fixture
def node():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=153)
    n = FlightSimNode(context=ctx)
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def test_node_defaults_are_off(node):
    assert node.simulator.wind is None and node._sensor is None
    for name, value in DEFAULTS.items():
        assert node.get_parameter(name).value == value, name


@pytest.mark.parametrize('name, value, reason', [
    ('wind_turbulence', 'gale', 'accepted: none, light, moderate, severe'),
    ('wind_gusts', [1.0, 2.0], '5 numbers per gust'),
    ('wind_gusts', [1.0, -0.5, 0.0, 0.0, 1.0], 'duration_s'),
    ('wind_steady_enu_m_s', [1.0, 2.0], '3 finite numbers'),
    ('sensor_delay_s', 0.015, 'whole number of sample periods'),
])
def test_invalid_values_are_refused_with_the_reason(node, name, value, reason):
    r = node.set_parameters([Parameter(name, value=value)])[0]
    assert not r.successful and reason in r.reason


def test_sensor_model_needs_imu_on_the_odom_grid(node):
    ok = node.set_parameters([Parameter('sensor_gyro_white_rad_s', value=0.01)])[0]
    assert ok.successful and node._sensor is not None
    r = node.set_parameters([Parameter('imu_rate_hz', value=50.0)])[0]
    assert not r.successful and 'imu_rate_hz' in r.reason


def test_wind_on_builds_the_field(node):
    r = node.set_parameters([Parameter('wind_turbulence', value='light'),
                             Parameter('wind_turbulence_altitude_m', value=20.0)])
    assert all(x.successful for x in r)
    assert node.simulator.wind is not None
    assert node.simulator.wind.params.altitude_m == 20.0
