"""The main job with the wind and sensor models on (flight_sim.yaml): the three nodes
over ROS fly the flight the cores fly in one process, bit for bit, the controller on the
noisy, delayed odometry, and the wind is recorded on its topic."""
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = """
name: disturbed_check
duration_s: 0.5
initial_state:
  position_ned_m: [0.0, 0.0, -30.0]
  velocity_body_m_s: [5.3, 0.0, 1.6]
  euler_deg: [0.0, 17.0, 0.0]
settings: {mode: flapping}
timeline:
  - {t: 0.3, label: frequency step, set: {frequency_hz: 9.5}}
"""
DISTURBANCES = {
    'wind_steady_enu_m_s': [0.5, -1.0, 0.1], 'wind_turbulence': 'moderate',
    'wind_turbulence_altitude_m': 30.0, 'wind_seed': 7,
    'wind_gusts': [0.4, 0.3, 0.0, 1.5, -0.5],
    'sensor_position_white_m': 0.05, 'sensor_velocity_bias_m_s': 0.05,
    'sensor_attitude_white_rad': 0.005, 'sensor_gyro_walk_rad_s_per_sqrt_s': 0.01,
    'sensor_delay_s': 0.02, 'sensor_seed': 3}


def test_disturbed_flight_is_the_same_over_ros_and_in_process(tmp_path):
    config = tmp_path / 'config'
    shutil.copytree(ROOT / 'config', config)
    (config / 'scenarios' / 'disturbed_check.yaml').write_text(SCENARIO)
    sim_file = config / 'flight_sim.yaml'
    data = yaml.safe_load(sim_file.read_text())
    data['flight_sim']['ros__parameters'].update(DISTURBANCES)
    sim_file.write_text(yaml.safe_dump(data))
    out = tmp_path / 'runs'
    proc = subprocess.run(
        [sys.executable, '-m', 'cpg_bringup.main_job', '--scenario', 'disturbed_check',
         '--config-dir', str(config), '--out', str(out), '--domain-id', '152'],
        cwd=ROOT, capture_output=True, text=True, timeout=240,
        env=dict(os.environ, CPG_FLIGHT_ROOT=str(ROOT)))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    run = next(out.iterdir())
    import json
    summary = json.loads((run / 'summary.json').read_text())
    cmp = summary['ros_vs_in_process']
    assert cmp["samples"] == 51
    assert cmp['max_abs_state_deviation'] < 1e-12
    counts = summary['topic_counts']
    assert counts["/wind"]["sent"] >= 50 and counts['/wind']['lost'] == 0
    # odom carries the measurement, ground_truth/odom the state the flight is analysed on
    from cpg_bringup.recording.reader import load as load_tables
    t = load_tables(run / 'recording', ['/odom', '/ground_truth/odom'], cache=False)
    meas, true = t['/odom'], t['/ground_truth/odom']
    assert len(meas) >= 51 and len(true) >= 51
    dx = meas['pose.pose.position.x'][:51] - true['pose.pose.position.x'][:51]
    assert 0.01 < np.std(dx) < 0.2                           # white 0.05 m, a 20 ms delay
    # the recorded wind is the model's, in ENU
    from cpg_bringup.recording.reader import load
    w = load(run / 'recording', ['/wind'], cache=False)['/wind']
    from cpg_flight_sim.disturbances import Disturbances
    from cpg_flight_sim.wind import WindField
    field = WindField(Disturbances.from_parameters(DISTURBANCES).wind, 0.001)
    k = np.rint(w.t / 0.001).astype(int)
    ned = np.array([field.at_step(i) for i in k])
    assert np.allclose(w['vector.x'], ned[:, 1], atol=1e-12)
    assert np.allclose(w['vector.y'], ned[:, 0], atol=1e-12)
    assert np.allclose(w['vector.z'], -ned[:, 2], atol=1e-12)
