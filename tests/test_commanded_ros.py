"""Commanded flight over ROS: setpoint events in a scenario, and a setpoint set live with
cpg_param while flying, each judged from the recording's /odom (docs/commanded_flight.md).
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import yaml

from cpg_bringup import commanded as C
from cpg_bringup.flightlog import from_recording
from test_main_job import ROOT, fly_main_job


def scenario(name, duration, timeline):
    return yaml.safe_dump({'name': name, 'duration_s': duration, 'command_path': 'trajectory',
                           'initial_state': C.INITIAL_STATE, 'settings': dict(C.SETTINGS),
                           'timeline': timeline}, sort_keys=False)


def test_setpoint_events_fly_over_ros_as_in_one_process(tmp_path):
    """A right turn with a climb, set by a scenario's setpoint event: flown by the nodes in
    lockstep, the same flight as the cores in one process, and the recording's /odom meets
    the tracking requirement after the step."""
    steps = [C.Step(5.5, 'flapping', 5.8, 0.2, -40.0), C.Step(11.0, 'end', 0, 0, 0)]
    text = scenario('turn_check', 11.0, [s.event() for s in steps[:-1]])
    run, out = fly_main_job(tmp_path, 'turn_check', text, 144)
    summary = json.loads((run / 'summary.json').read_text())
    cmp = summary['ros_vs_in_process']
    assert cmp['samples'] == 1101
    assert cmp['max_abs_position_ned'] < 1e-9 and cmp['max_abs_velocity_body'] < 1e-9
    log = from_recording(run / 'recording')
    res = C.judge(log.t, log.position_ned, log.velocity_body, log.euler, steps)
    print(res['steps'], res['roll_max_deg'])
    step = res['steps'][0]
    assert step['ok'], step
    assert res['roll_ok']
    # A right turn: the ENU heading rate is negative, the roll positive (NED, right wing down).
    ta, _, rate, _ = C.beat_averages(log.t, log.position_ned, log.velocity_body, log.euler)
    late = ta > 9.0
    assert math.degrees(rate[late].mean()) < -32.0
    assert np.degrees(log.euler[log.t > 9.0, 0]).mean() > 10.0


def test_a_turn_set_live_with_cpg_param_is_flown_and_ended(tmp_path):
    """Straight flight under setpoint control, in lockstep at real time
    (--real-time-factor 1); while it flies, `cpg_param set flight_controller
    setpoint.turn_rate_deg_s 40` (a left turn) at about 8 s and 0 at about 16 s: the
    recording shows the turn held, then straight flight again."""
    import shutil
    import fault_helpers as fh
    from rosgraph_msgs.msg import Clock
    config = tmp_path / 'config'
    shutil.copytree(ROOT / 'config', config)
    duration = 24.0
    (config / 'scenarios' / 'live_check.yaml').write_text(scenario('live_check', duration, []))
    out = tmp_path / 'runs'
    domain = 145
    env = dict(os.environ, CPG_FLIGHT_ROOT=str(ROOT), ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen(
        [sys.executable, '-m', 'cpg_bringup.main_job', '--scenario', 'live_check',
         '--no-compare', '--real-time-factor', '1', '--config-dir', str(config), '--out',
         str(out), '--domain-id', str(domain)], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, env=env)

    def cpg_param(*args):
        r = subprocess.run([sys.executable, '-m', 'cpg_bringup.param_cli', *args], env=env,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        return r.stdout

    probe = fh.Probe(domain)
    try:
        clock = probe.listen('/clock', Clock, fh.BEST_EFFORT)

        def now():
            return fh.stamp_s(clock[-1][1].clock) if clock else 0.0
        # The set takes effect somewhere between the simulated times before and after the
        # command returns (at real time the command itself takes a second or so): the turn
        # is judged from the earlier, held until the earlier of the turn's end.
        probe.wait(lambda: now() > 8.0, 120, 'simulated time 8 s')
        t_on = now()
        cpg_param('set', 'flight_controller', 'setpoint.turn_rate_deg_s', '40')
        t_on_done = now()
        probe.wait(lambda: now() > 16.0, 120, 'simulated time 16 s')
        t_off = now()
        cpg_param('set', 'flight_controller', 'setpoint.turn_rate_deg_s', '0')
        t_off_done = now()
        text, _ = proc.communicate(timeout=240)
    finally:
        probe.close()
        if proc.poll() is None:            # a failed wait: Ctrl-C stops the job and its nodes
            import signal
            proc.send_signal(signal.SIGINT)
            try:
                proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
    assert proc.returncode == 0, text[-3000:]
    run = next(out.iterdir())
    log = from_recording(run / 'recording')
    assert log.t[-1] > duration - 0.5
    steps = [C.Step(t_on, 'flapping', 5.8, 0.0, 40.0), C.Step(t_off, 'flapping', 5.8, 0.0, 0.0),
             C.Step(duration, 'end', 0, 0, 0)]
    res = C.judge(log.t, log.position_ned, log.velocity_body, log.euler, steps)
    print(f'set at {t_on:.2f} s and {t_off:.2f} s:', res['steps'])
    ta, _, rate, _ = C.beat_averages(log.t, log.position_ned, log.velocity_body, log.euler)
    rate_deg = np.degrees(rate)
    # The turn held (left: ENU positive) before it is ended, and straight flight after.
    turn = (ta > t_on_done + 3.0) & (ta < t_off)
    assert np.all(np.abs(rate_deg[turn] - 40.0) <= 8.0), rate_deg[turn]
    assert np.all(np.abs(rate_deg[ta > t_off_done + 3.0]) <= 8.0)
    assert np.max(np.abs(np.degrees(log.euler[:, 0]))) < 75.0

