"""The live view end to end: `make run --live` as a Foxglove app sees it, and the recording.

A WebSocket client speaks the Foxglove protocol to the running `live_view` (the
subprotocol foxglove-sdk's server speaks, `foxglove.sdk.v1`; the protocol is the one
first published as `foxglove.websocket.v1`), reads the advertised channels, subscribes
and decodes /tf with `rosbags` from the schema text the server advertised, during a
short lockstep flight. The same flight without the view gives the real-time factor to
compare. Both recordings hold /tf and /robot_description and every message decodes with
`rosbags`.
"""
import asyncio
import json
import os
import pathlib
import shutil
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
SEP = '\n' + '=' * 80 + '\n'
SCENARIO = """
name: view_check
duration_s: 2.0
initial_state:
  position_ned_m: [0.0, 0.0, -30.0]
  velocity_body_m_s: [5.3, 0.0, 1.6]
  euler_deg: [0.0, 17.0, 0.0]
settings: {mode: flapping}
timeline:
  - {t: 1.0, label: roll command, ramp_s: 0.5, set: {roll_ref_deg: 5.0}}
"""
SUBSCRIBE = ('/tf', '/robot_description', '/odom', '/cpg_state', '/live_view/trail',
             '/live_view/wing_forces')


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


async def _client(port, proc, timeout_s=240.0):
    """Connect (retrying while the server starts), subscribe, collect until proc exits."""
    import websockets
    end = time.monotonic() + timeout_s
    ws = None
    while ws is None:
        if proc.poll() is not None or time.monotonic() > end:
            return None
        try:
            ws = await websockets.connect(
                f'ws://127.0.0.1:{port}', max_size=None,
                subprotocols=['foxglove.sdk.v1', 'foxglove.websocket.v1'])
        except (OSError, websockets.exceptions.InvalidHandshake):
            await asyncio.sleep(0.1)
    got = {'subprotocol': ws.subprotocol, 'server_info': None, 'channels': {},
           'messages': {}, 'times': []}
    subs = {}
    try:
        while proc.poll() is None and time.monotonic() < end:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=0.2)
            except asyncio.TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:
                break
            if isinstance(frame, str):
                m = json.loads(frame)
                if m['op'] == 'status' and 'Unknown channel ID' in m.get('message', ''):
                    # foxglove-sdk 0.30 can refuse a subscription sent right after the
                    # channel's advertisement (measured); ask again, as an app would.
                    cid = int(m['message'].rsplit(':', 1)[1])
                    topic = next(t for t, c in got['channels'].items() if c['id'] == cid)
                    sid = len(subs) + 1
                    subs[sid] = topic
                    await asyncio.sleep(0.05)
                    await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                        {'id': sid, 'channelId': cid}]}))
                    got['resubscribed'] = got.get('resubscribed', 0) + 1
                elif m['op'] == 'serverInfo':
                    got['server_info'] = m
                elif m['op'] == 'advertise':
                    new = []
                    for c in m['channels']:
                        got['channels'][c['topic']] = c
                        if c['topic'] in SUBSCRIBE:
                            sid = len(subs) + 1
                            subs[sid] = c['topic']
                            new.append({'id': sid, 'channelId': c['id']})
                    if new:
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))
            elif frame[0] == 0x01:                       # message data
                sid, log_ns = struct.unpack_from('<IQ', frame, 1)
                got['messages'].setdefault(subs[sid], []).append(
                    (log_ns, time.monotonic(), bytes(frame[13:])))
            elif frame[0] == 0x02:                       # time
                got['times'].append(struct.unpack_from('<Q', frame, 1)[0])
    finally:
        await ws.close()
    return got


def _run(tmp, config, name, domain, live_port=None):
    out = tmp / f'runs_{name}'
    cmd = [sys.executable, '-m', 'cpg_bringup.main_job', '--scenario', 'view_check',
           '--config-dir', str(config), '--out', str(out), '--domain-id', str(domain),
           '--no-compare']
    if live_port:
        cmd += ['--live', '--live-port', str(live_port)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=dict(os.environ, CPG_FLIGHT_ROOT=str(ROOT)))
    got = asyncio.run(_client(live_port, proc)) if live_port else None
    stdout, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, stdout[-3000:]
    run_dir = next(out.iterdir())
    summary = json.loads((run_dir / 'summary.json').read_text())
    return {'dir': run_dir, 'stdout': stdout, 'summary': summary, 'client': got}


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('live_view')
    config = tmp / 'config'
    shutil.copytree(ROOT / 'config', config)
    (config / 'scenarios' / 'view_check.yaml').write_text(SCENARIO)
    live = _run(tmp, config, 'live', 203, live_port=_free_port())
    plain = _run(tmp, config, 'plain', 204)
    return {'live': live, 'plain': plain}


def _typestore(schema_name, text):
    """A rosbags typestore holding the types of an advertised ros2msg schema text."""
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    store = get_typestore(Stores.EMPTY)
    blocks = text.split(SEP)
    types = dict(get_types_from_msg(blocks[0], schema_name))
    for block in blocks[1:]:
        head, _, body = block.partition('\n')
        assert head.startswith('MSG: ')
        types.update(get_types_from_msg(body, head[5:].strip()))
    store.register(types)
    return store


def test_server_speaks_the_foxglove_protocol_and_advertises_the_flight(runs):
    got = runs['live']['client']
    assert got is not None, 'no connection to the live view'
    assert got['subprotocol'] == 'foxglove.sdk.v1'
    assert 'time' in got['server_info']['capabilities']
    ch = got['channels']
    for topic, schema in (('/tf', 'tf2_msgs/msg/TFMessage'),
                          ('/robot_description', 'std_msgs/msg/String'),
                          ('/odom', 'nav_msgs/msg/Odometry'),
                          ('/cpg_state', 'cpg_interfaces/msg/CpgState'),
                          ('/aero_wrench_right', 'geometry_msgs/msg/WrenchStamped')):
        assert ch[topic]['encoding'] == 'cdr' and ch[topic]['schemaEncoding'] == 'ros2msg'
        assert ch[topic]['schemaName'] == schema
    for topic in ('/live_view/trail', '/live_view/wing_forces'):
        assert ch[topic]['schemaName'] == 'foxglove.SceneUpdate'
        assert ch[topic]['encoding'] == 'protobuf'


def test_transforms_decode_during_the_flight_and_are_the_recorded_ones(runs):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    got = runs['live']['client']
    ch = got['channels']['/tf']
    store = _typestore(ch['schemaName'], ch['schema'])
    tf = got['messages']['/tf']
    assert len(tf) >= 30
    stamps, alt = [], []
    for log_ns, _, payload in tf:
        msg = store.deserialize_cdr(payload, 'tf2_msgs/msg/TFMessage')
        by_child = {t.child_frame_id: t for t in msg.transforms}
        assert {'base_link', 'right_wing', 'left_wing', 'right_flap_link'} <= set(by_child)
        body = by_child['base_link']
        assert body.header.frame_id == 'odom'
        s = body.header.stamp.sec * 10 ** 9 + body.header.stamp.nanosec
        assert log_ns == s                       # the message's log time is simulated time
        stamps.append(s)
        alt.append(body.transform.translation.z)
    stamps = np.array(stamps) * 1e-9
    assert np.all(np.diff(stamps) > 0)           # the latest state, in order
    assert stamps[0] < 0.5 and stamps[-1] > 1.5  # throughout the 2-s flight
    assert 25.0 < min(alt) and max(alt) < 40.0   # ENU up: 30 m at the start
    # arrived while the flight ran, spread over it (not in one burst at the end)
    arrival = np.array([a for _, a, _ in tf])
    assert arrival[-1] - arrival[0] > 0.5
    # each is a message of the recording, byte for byte (the view forwards, not re-encodes)
    recorded = {}
    with AnyReader([runs['live']['dir'] / 'recording'],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/tf']
        for _, t_ns, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, 'tf2_msgs/msg/TFMessage')
            st = m.transforms[0].header.stamp
            recorded[st.sec * 10 ** 9 + st.nanosec] = bytes(raw)
    for log_ns, _, payload in tf:
        assert recorded[log_ns] == payload


def test_robot_description_and_scenes_are_served(runs):
    from cpg_flight_sim.params import JOINT_NAMES
    from cpg_flight_sim.robot_model import parse_urdf
    got = runs['live']['client']
    ch = got['channels']['/robot_description']
    store = _typestore(ch['schemaName'], ch['schema'])
    desc = got['messages']['/robot_description']
    urdf = store.deserialize_cdr(desc[-1][2], 'std_msgs/msg/String').data
    assert set(parse_urdf(urdf).actuated_joints) == set(JOINT_NAMES)
    # the trail and the force arrows were drawn during the flight
    assert len(got['messages'].get('/live_view/trail', [])) >= 5
    assert len(got['messages'].get('/live_view/wing_forces', [])) >= 30
    assert got['times'] and max(got['times']) >= 1.5e9     # the server's clock: sim time


@pytest.mark.parametrize('which', ['live', 'plain'])
def test_recording_holds_tf_and_robot_description_and_decodes_with_rosbags(runs, which):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    from cpg_flight_sim.robot_model import parse_urdf
    n, topics, urdf = 0, {}, None
    with AnyReader([runs[which]['dir'] / 'recording'],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)      # strict: raises on a bad size
            topics[conn.topic] = topics.get(conn.topic, 0) + 1
            if conn.topic == '/robot_description':
                urdf = msg.data
            n += 1
    assert topics.get('/tf', 0) >= 190                        # 100 Hz of the 2-s flight
    assert topics.get('/robot_description') == 1
    assert parse_urdf(urdf).base_link == 'base_link'
    print(f'{which}: {n} messages decoded with rosbags')


def test_the_view_does_not_slow_or_change_the_lockstep_flight(runs):
    live, plain = runs['live']['summary'], runs['plain']['summary']
    rtf_live, rtf_plain = live['ros_lockstep_rtf'], plain['ros_lockstep_rtf']
    print(f'lockstep real-time factor: {rtf_plain:.2f} without the view, {rtf_live:.2f} '
          f'with it ({len(runs["live"]["client"]["messages"]["/tf"])} /tf messages '
          'received by the client)')
    # Loose: a view that held the flight back (back-pressure) would stall it outright; its
    # CPU share (and this client's, in this process) on a loaded 2-core machine took the
    # factor to 0.48-1.1 of the one without it in these runs (docs/visualization.md).
    assert rtf_live > 0.2 * rtf_plain
    # Lockstep stays deterministic with the view: the same flight, number for number.
    assert live['flight'] == plain['flight']


def test_render_draws_the_recorded_vehicle(runs, tmp_path):
    from cpg_bringup.viz.render import load_tf, render
    from cpg_flight_sim.robot_model import parse_urdf
    rec = runs['plain']['dir'] / 'recording'
    urdf, stamps, tfs = load_tf(rec)
    model = parse_urdf(urdf)
    info = render(rec, 1.0, tmp_path / 'vehicle.png')
    assert (tmp_path / 'vehicle.png').stat().st_size > 10_000
    assert info['t_s'] == pytest.approx(1.0, abs=0.006)
    # every visual of the URDF was drawn (6 faces a box or prism)
    assert info['faces'] == 6 * sum(len(v) for v in model.visuals.values())
