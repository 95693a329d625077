"""The main job end to end on a short scenario: four installed nodes in lockstep, recorded.

What a user of `make run` relies on: the run folder, a recording from t = 0 in which
every message decodes and nothing the nodes sent is missing, the summary, the figures,
and the same flight as the cores in one process.
"""
import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = """
name: short_check
duration_s: 1.5
initial_state:
  position_ned_m: [0.0, 0.0, -30.0]
  velocity_body_m_s: [5.3, 0.0, 1.6]
  euler_deg: [0.0, 17.0, 0.0]
settings: {mode: flapping}
timeline:
  - {t: 0.3, label: frequency step, set: {frequency_hz: 9.5}}
  - {t: 1.0, label: roll command, ramp_s: 0.5, set: {roll_ref_deg: 5.0}}
"""


def fly_main_job(tmp, name, text, domain_id):
    """`make run` of scenario `text` (named `name`) in a copy of config/: (run folder,
    stdout)."""
    config = tmp / 'config'
    shutil.copytree(ROOT / 'config', config)
    (config / 'scenarios' / f'{name}.yaml').write_text(text)
    out = tmp / 'runs'
    proc = subprocess.run(
        [sys.executable, '-m', 'cpg_bringup.main_job', '--scenario', name,
         '--config-dir', str(config), '--out', str(out), '--domain-id', str(domain_id)],
        cwd=ROOT, capture_output=True, text=True, timeout=240,
        env=dict(os.environ, CPG_FLIGHT_ROOT=str(ROOT)))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    runs = list(out.iterdir())
    assert len(runs) == 1
    return runs[0], proc.stdout


@pytest.fixture(scope='module')
def run_dir(tmp_path_factory):
    return fly_main_job(tmp_path_factory.mktemp('main_job'), 'short_check', SCENARIO, 141)


def test_run_folder_holds_recording_summary_and_figures(run_dir):
    path, _ = run_dir
    for name in ('summary.json', 'body_states.png', 'cpg_outputs.png', 'ground_track.png',
                 'flight_path_3d.png', 'flight_ros.npz', 'recording/metadata.yaml'):
        assert (path / name).is_file(), name
    assert list((path / 'recording').glob('*.mcap'))
    assert {p.name for p in (path / 'logs').glob('*.log')} == {
        'recorder.log', 'flight_sim.log', 'cpg_network.log', 'flight_controller.log'}


def test_ros_flight_equals_the_in_process_flight(run_dir):
    path, stdout = run_dir
    summary = json.loads((path / 'summary.json').read_text())
    cmp = summary['ros_vs_in_process']
    assert cmp['samples'] == 151                     # every 10 ms odometry of 1.5 s
    assert cmp['t_span_s'] == [0.0, 1.5]
    # The two paths run the same compiled kernels on the same numbers: they agree to
    # round-off (the contract is 1e-12; measured 2.7e-15 in position over the 1.5 s).
    assert cmp['max_abs_position_ned'] < 1e-12 and cmp['max_abs_velocity_body'] < 1e-12
    assert cmp['max_abs_rates_body'] < 1e-12
    assert cmp['max_abs_state_deviation'] < 1e-12
    assert cmp['sync_samples'] >= 150 and cmp['max_abs_sync_errors'] < 1e-12   # cpg_state
    assert 'largest state deviation' in stdout


def test_every_sent_message_is_recorded_and_decodes(run_dir):
    from mcap_ros2.reader import read_ros2_messages
    path, stdout = run_dir
    counts = json.loads((path / 'summary.json').read_text())['topic_counts']
    for topic in ('/joint_commands', '/cpg_parameters', '/cpg_state', '/odom', '/imu',
                  '/aero_wrench', '/clock'):
        assert counts[topic]['sent'] > 0 and counts[topic]['lost'] == 0, (topic, counts[topic])
    decoded = {}
    for mcap in sorted((path / 'recording').glob('*.mcap')):
        for m in read_ros2_messages(str(mcap)):
            decoded[m.channel.topic] = decoded.get(m.channel.topic, 0) + 1
    for topic, c in counts.items():
        assert decoded.get(topic, 0) == c['recorded'], topic
    assert 'sent  recorded  lost' in stdout


def test_recording_starts_at_t0_and_commands_follow_the_cpg(run_dir):
    from cpg_bringup.recording.reader import load
    path, _ = run_dir
    tables = load(path / 'recording', cache=False)
    odom = tables['/odom']
    assert odom.t[0] == 0.0
    js = tables['/joint_commands']
    steps = np.round(np.diff(np.unique(js.t)) / 1e-3)
    assert np.all(steps == 1)                        # one command per 1 ms CPG step
    assert js.t[0] == 0.0 and js.t[-1] >= 1.49


def test_ctrl_c_stops_every_node_and_leaves_a_valid_run_folder(tmp_path):
    import signal
    import time
    config = tmp_path / 'config'
    shutil.copytree(ROOT / 'config', config)
    (config / 'scenarios' / 'long.yaml').write_text(
        SCENARIO.replace('short_check', 'long').replace('duration_s: 1.5', 'duration_s: 60'))
    out = tmp_path / 'runs'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'cpg_bringup.main_job', '--scenario', 'long', '--no-compare',
         '--config-dir', str(config), '--out', str(out), '--domain-id', '142'],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env=dict(os.environ, CPG_FLIGHT_ROOT=str(ROOT)))
    # Start-up and some flight: until the recording holds data (a loaded machine starts
    # slower than 8 s), then two seconds more.
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline and proc.poll() is None:
        bags = list(out.glob('*/recording/*.mcap')) if out.exists() else []
        if bags and max(b.stat().st_size for b in bags) > 50_000:
            break
        time.sleep(0.5)
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, text[-2000:]
    assert 'interrupted (Ctrl-C)' in text and 'Traceback' not in text
    run = next(out.iterdir())
    counts = json.loads((run / 'recording' / 'counts.json').read_text())
    assert counts['complete'] is True and counts['topics']['/odom']['count'] > 10
    summary = json.loads((run / 'summary.json').read_text())
    assert summary['termination'].startswith('interrupted') and 0 < summary['simulated_s'] < 60
    ps = subprocess.run(['pgrep', '-f', str(run)], capture_output=True, text=True)
    assert ps.stdout.strip() == ''        # no node of this run is left


def test_the_trajectory_command_path_flies_the_same_over_ros(tmp_path):
    """A scenario on the trajectory command path (docs/architecture.md): the CPG node sends
    each control period's points as one JointTrajectory, the simulator node interpolates
    them (cubic Hermite), and the flight is the in-process one to round-off; the recording's
    trajectories give the CPG's commands back at every 1-ms step."""
    from cpg_bringup.flightlog import joint_commands
    from cpg_bringup.recording.reader import load
    run, _ = fly_main_job(tmp_path, 'short_trajectory', SCENARIO.replace(
        'short_check', 'short_trajectory').replace(
        'duration_s: 1.5', 'duration_s: 1.0\ncommand_path: trajectory'), 143)
    summary = json.loads((run / 'summary.json').read_text())
    cmp = summary['ros_vs_in_process']
    assert cmp['samples'] == 101
    assert cmp['max_abs_position_ned'] < 1e-12 and cmp['max_abs_velocity_body'] < 1e-12
    assert cmp['max_abs_rates_body'] < 1e-12
    counts = summary['topic_counts']
    assert counts['/joint_trajectory']['sent'] >= 100 and counts['/joint_trajectory']['lost'] == 0
    tables = load(run / 'recording', cache=False)
    assert '/joint_commands' not in tables or not len(tables['/joint_commands'])
    t, names, pos, vel = joint_commands(tables)
    assert np.all(np.round(np.diff(t) / 1e-3) == 1) and t[0] == 0.0 and t[-1] >= 0.99
    assert names[0] == 'right_flap' and pos.shape == vel.shape == (len(t), 6)
