"""The order of the CPG -> simulator command path (docs/architecture.md).

The closed loop is flown for 0.12 s with the step halved everywhere (CPG, command points,
physics; the controller's period fixed at 20 ms), and the airspeed difference between
successive halvings gives the observed order p = log2(e(2h) / e(h)). Holding each command
and extrapolating it by its rate (the per-step JointState path) is first order whatever the
integrators; cubic Hermite interpolation through a period's points (the JointTrajectory
path) gives RK4's order back, near 4 (measured 3.1, 3.7, 3.9 from 4 ms down to 0.25 ms).
"""
import dataclasses

import numpy as np
import pytest

from cpg_bringup.closed_loop import ClosedLoop, LoopOptions
from cpg_controller.controller import ControllerSettings
from cpg_flight_sim.params import load_vehicle_config

STEPS_S = (0.004, 0.002, 0.001, 0.0005)


def _velocity_after(h, interpolation, duration_s=0.12, period_s=0.02):
    vc = load_vehicle_config()
    vehicle = dataclasses.replace(vc, sim=dataclasses.replace(vc.sim, step_s=h))
    loop = ClosedLoop(settings=ControllerSettings(), vehicle=vehicle, options=LoopOptions(
        control_period_s=period_s, cpg_step_s=h, record_joints=False,
        command_interpolation=interpolation))
    for _ in range(int(round(duration_s / period_s))):
        loop.step_tick()
    assert loop.event is None
    return loop.sim.state[3:6]


def _orders(interpolation):
    v = [_velocity_after(h, interpolation) for h in STEPS_S]
    errors = np.array([np.linalg.norm(a - b) for a, b in zip(v, v[1:])])
    return errors, np.log2(errors[:-1] / errors[1:])


def test_held_commands_are_first_order():
    errors, orders = _orders('hold')
    assert np.all(np.abs(orders - 1.0) < 0.15), orders
    assert errors[-1] > 0.05            # m/s at 1 ms against 0.5 ms: a real bias


@pytest.mark.parametrize('interpolation', ['hermite'])
def test_hermite_interpolated_commands_are_at_least_third_order(interpolation):
    errors, orders = _orders(interpolation)
    assert np.all(orders > 2.8), orders
    assert errors[-1] < 1e-5            # m/s at 1 ms against 0.5 ms


def test_the_scenario_names_its_command_path_and_loops_default_to_joint_state():
    from cpg_bringup.closed_loop import command_path
    from cpg_controller.scenario import scenario_from_mapping
    base = {'name': 's', 'duration_s': 1.0}
    loop = ClosedLoop(scenario=scenario_from_mapping(base))
    assert loop.options.command_interpolation == 'hold'
    loop = ClosedLoop(scenario=scenario_from_mapping(dict(base, command_path='trajectory')))
    assert loop.options.command_interpolation == 'hermite'
    with command_path('trajectory'):
        assert ClosedLoop().options.command_interpolation == 'hermite'
        # a scenario's own path wins over the block's
        loop = ClosedLoop(scenario=scenario_from_mapping(dict(base, command_path='joint_state')))
        assert loop.options.command_interpolation == 'hold'
    assert ClosedLoop().options.command_interpolation == 'hold'
    with pytest.raises(ValueError, match='command_path'):
        scenario_from_mapping(dict(base, command_path='spline'))
    with pytest.raises(ValueError, match='accepted'):
        with command_path('spline'):
            pass
