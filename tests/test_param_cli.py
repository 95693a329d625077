"""cpg_param (the `ros2 param` stand-in) against the installed controller node."""
import os
import pathlib
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOMAIN = '143'
ENV = dict(os.environ, ROS_DOMAIN_ID=DOMAIN)


def cpg_param(*args):
    return subprocess.run([sys.executable, '-m', 'cpg_bringup.param_cli', *args], env=ENV,
                          capture_output=True, text=True, timeout=60)


@pytest.fixture(scope='module')
def controller():
    exe = ROOT / 'install/cpg_controller/lib/cpg_controller/flight_controller_node'
    proc = subprocess.Popen([str(exe), '--ros-args', '--params-file',
                             str(ROOT / 'config/flight_controller.yaml')], env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    yield proc
    proc.terminate()
    proc.wait(timeout=10)


def test_set_then_get_while_running(controller):
    r = cpg_param('set', 'flight_controller', 'roll_ref_deg', '12', 'yaw_damping', 'false')
    assert r.returncode == 0, r.stderr
    r = cpg_param('get', 'flight_controller', 'roll_ref_deg', 'yaw_damping')
    assert r.stdout.split('\n')[:2] == ['roll_ref_deg = 12.0', 'yaw_damping = False']


def test_invalid_and_unknown_are_refused_and_change_nothing(controller):
    before = cpg_param('get', 'flight_controller', 'frequency_hz').stdout
    r = cpg_param('set', 'flight_controller', 'frequency_hz', '-3')
    assert r.returncode == 1 and 'refused' in r.stderr and 'frequency_hz' in r.stderr
    r = cpg_param('set', 'flight_controller', 'no_such_gain', '1')
    assert r.returncode == 1 and "no parameter 'no_such_gain'" in r.stderr
    assert cpg_param('get', 'flight_controller', 'frequency_hz').stdout == before


def test_list_shows_descriptions(controller):
    r = cpg_param('list', 'flight_controller')
    assert r.returncode == 0
    assert any(line.startswith('k_phi = ') and '#' in line for line in r.stdout.splitlines())


def test_missing_node_is_one_line():
    r = cpg_param('--timeout', '2', 'get', 'nobody_here', 'x')
    assert r.returncode != 0 and 'not found' in r.stderr and 'Traceback' not in r.stderr


def test_array_settings_set_and_refused_while_running(controller):
    """The per-beat gains are double arrays: set whole, checked for length and NaN."""
    r = cpg_param('set', 'flight_controller', 'beat_state_ref',
                  '[5.8, 0, 0.44, 0, 0.36, 0, -2.5, 0]')
    assert r.returncode == 0, r.stderr
    r = cpg_param('get', 'flight_controller', 'beat_state_ref')
    assert r.stdout.startswith('beat_state_ref = [5.8, 0.0, 0.44, 0.0, 0.36, 0.0, -2.5, 0.0]')
    r = cpg_param('set', 'flight_controller', 'beat_gain', '[1.0, 2.0]')
    assert r.returncode == 1 and 'must be 48 finite numbers' in r.stderr


def test_setpoint_parameters_inside_and_outside_the_envelope(controller):
    """setpoint.* are live parameters; one outside the envelope is refused with its
    bounds and changes nothing."""
    r = cpg_param('set', 'flight_controller', 'setpoint.turn_rate_deg_s', '-45',
                  'setpoint.airspeed_m_s', '5.6')
    assert r.returncode == 0, r.stderr
    r = cpg_param('get', 'flight_controller', 'setpoint.turn_rate_deg_s')
    assert r.stdout.strip() == 'setpoint.turn_rate_deg_s = -45.0'
    r = cpg_param('set', 'flight_controller', 'setpoint.turn_rate_deg_s', '170')
    assert r.returncode == 1 and 'outside the flight envelope' in r.stderr
    assert 'turn rate +-' in r.stderr and 'airspeed' in r.stderr
    r = cpg_param('get', 'flight_controller', 'setpoint.turn_rate_deg_s')
    assert r.stdout.strip() == 'setpoint.turn_rate_deg_s = -45.0'
    r = cpg_param('list', 'flight_controller')
    assert any(line.startswith('setpoint.climb_rate_m_s = ') and 'up positive' in line
               for line in r.stdout.splitlines())
