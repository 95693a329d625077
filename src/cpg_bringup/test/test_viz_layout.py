"""config/foxglove_layout.json: generated, reading only topics and fields that exist, and its
user script (body states from /odom) against the project's own frame conversions."""
import json
import pathlib
import re
import shutil
import subprocess

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cpg_bringup import live_view, ros_flight
from cpg_bringup.recording import msgdefs
from cpg_bringup.viz import body_state, layout
from cpg_flight_sim import frames
from cpg_flight_sim.node import ros_to_state

ROOT = pathlib.Path(__file__).resolve().parents[3]


def test_the_committed_layout_is_the_generated_one():
    committed = (ROOT / 'config' / 'foxglove_layout.json').read_text()
    assert committed == layout.layout_json(), \
        'regenerate it: python -m cpg_bringup.viz.layout'


def _values(node):
    if isinstance(node, dict):
        for k, v in node.items():
            if k == 'value' and isinstance(v, str):
                yield v
            else:
                yield from _values(v)
    elif isinstance(node, list):
        for v in node:
            yield from _values(v)


def _fields(type_name):
    text = msgdefs.find_msg_file(type_name).read_text()
    return {line.split()[1] for line in text.splitlines()
            if line.strip() and not line.strip().startswith('#') and len(line.split()) > 1}


def test_every_plotted_path_names_a_topic_and_field_that_exist():
    recorded = {e.split('=')[0]: e.split('=')[1].split('@')[0] for e in ros_flight.PRESET_TOPICS}
    data = json.loads(layout.layout_json())
    values = list(_values(data['content']))
    assert values
    for value in values:
        topic, _, path = value.partition('.')
        field = re.sub(r'\[.*', '', path.split('.')[0])
        if topic == body_state.OUTPUT_TOPIC:
            assert field in body_state.FIELDS, value
        else:
            assert topic in recorded, f'{topic} is not recorded by make run'
            assert field in _fields(recorded[topic]), value
    three_d = data['content']['items'][0]['content']['config']['topics']
    for topic in three_d:
        assert topic in recorded or topic in (live_view.TRAIL_TOPIC, live_view.FORCES_TOPIC)
    assert set(layout.LIVE_TOPICS) == {live_view.TRAIL_TOPIC, live_view.FORCES_TOPIC}
    for topic in layout.ROS_TOPICS:
        assert topic in recorded and topic in live_view.DEFAULT_TOPICS


def _plain_js():
    src = body_state.SOURCE
    block = src.split('// --- plain', 1)[1].split('// --- end plain', 1)[0]
    block = block.split('\n', 1)[1]
    return re.sub(r':\s*(number|BodyState)\b', '', block)


@pytest.mark.skipif(shutil.which('node') is None, reason='node (JavaScript) not installed')
def test_body_state_script_agrees_with_the_frames_module(tmp_path):
    """The user script's angles are the simulator's Euler angles of the same state, its
    heading rate the derivative of its heading (finite difference of a rotation by the
    body rates), its climb the upward speed."""
    rng = np.random.default_rng(3)
    cases = []
    for _ in range(30):
        q = Rotation.from_euler('ZYX', [rng.uniform(-3, 3), rng.uniform(-1.2, 1.2),
                                        rng.uniform(-3, 3)]).as_quat()
        cases.append({'p': list(rng.uniform(-50, 50, 3)), 'q': list(q),
                      'v': list(rng.uniform(-6, 6, 3)), 'w': list(rng.uniform(-3, 3, 3))})
    script = tmp_path / 'check.js'
    script.write_text(_plain_js() + '\nconst cases = ' + json.dumps(cases) + ';\n'
                      'console.log(JSON.stringify(cases.map(c => bodyState(c.p[2], '
                      'c.q[0], c.q[1], c.q[2], c.q[3], c.v[0], c.v[1], c.v[2], c.w[1], '
                      'c.w[2]))));\n')
    out = json.loads(subprocess.run(['node', str(script)], capture_output=True, text=True,
                                    check=True, timeout=30).stdout)
    dt = 1e-6
    for c, got in zip(cases, out):
        x = ros_to_state(c['p'], c['q'], c['v'], c['w'])          # NED / FRD
        roll, pitch, heading = frames.euler_from_quat(x[6:10])
        assert got['roll_deg'] == pytest.approx(np.degrees(roll), abs=1e-9)
        assert got['pitch_deg'] == pytest.approx(np.degrees(pitch), abs=1e-9)
        assert got['heading_deg'] == pytest.approx(np.degrees(heading), abs=1e-9)
        # rotate by the body rates for dt: the heading's change over dt
        q2 = (Rotation.from_quat(x[6:10]) * Rotation.from_rotvec(x[10:13] * dt)).as_quat()
        dpsi = (frames.euler_from_quat(q2)[2] - heading + np.pi) % (2 * np.pi) - np.pi
        assert got['heading_rate_deg_s'] == pytest.approx(np.degrees(dpsi / dt), rel=1e-4,
                                                          abs=1e-3)
        v_enu = Rotation.from_quat(c['q']).apply(c['v'])
        assert got['climb_m_s'] == pytest.approx(v_enu[2], abs=1e-12)
        assert got['altitude_m'] == pytest.approx(-x[2], abs=1e-12)
        assert got['angle_of_attack_deg'] == pytest.approx(
            np.degrees(np.arctan2(x[5], x[3])), abs=1e-9)
