"""The recorder node as the stack runs it: installed executable, SIGINT/SIGKILL, real messages.

Decoded independently with mcap-ros2-support and with rosbags (a strict reader:
it refuses a CDR payload of the wrong size), besides our own reader.
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from cpg_bringup.launcher import GraphProbe, resolve_executable
from cpg_bringup.recording.reader import load

FIXTURES = Path(__file__).parent / 'fixtures'
PUBLISHER = FIXTURES / 'publish_all_types.py'

STACK_TYPES = {
    '/joint_commands': 'sensor_msgs/msg/JointState', '/odom': 'nav_msgs/msg/Odometry',
    '/imu': 'sensor_msgs/msg/Imu', '/aero_wrench': 'geometry_msgs/msg/WrenchStamped',
    '/clock': 'rosgraph_msgs/msg/Clock', '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/cpg_parameters': 'cpg_interfaces/msg/CpgParameters',
    '/cpg_state': 'cpg_interfaces/msg/CpgState', '/path': 'geometry_msgs/msg/PoseArray',
    '/wingtip': 'geometry_msgs/msg/PointStamped', '/flight_mode': 'std_msgs/msg/String',
    '/late_topic': 'std_msgs/msg/String',
}


def ros_env(domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    return env


def start_recorder(bag, domain, *params):
    exe = resolve_executable('cpg_bringup', 'recorder_node')
    argv = [str(exe), '--ros-args', '-p', f'output:={bag}']
    for p in params:
        argv += ['-p', p]
    log = open(str(bag) + '.log', 'w')
    proc = subprocess.Popen(argv, env=ros_env(domain), stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    with GraphProbe(env=ros_env(domain)) as g:
        g.wait_for_node('/recorder', timeout=15)
    return proc


def publish(domain, out, *args):
    return subprocess.run([sys.executable, str(PUBLISHER), '--out', str(out), *args],
                          env=ros_env(domain), check=True, timeout=60)


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """A recorder run stopped with SIGINT after every stack type was published."""
    tmp = tmp_path_factory.mktemp('rec')
    bag = tmp / 'bag'
    domain = 215
    rec = start_recorder(bag, domain, 'chunk_size:=65536')
    try:
        publish(domain, tmp / 'sent.json', '--count', '200', '--rate', '200',
                '--late-after', '1.0')
    finally:
        time.sleep(0.3)
        rec.send_signal(signal.SIGINT)
        code = rec.wait(20)
    return {'bag': bag, 'code': code, 'sent': json.loads((tmp / 'sent.json').read_text()),
            'log': Path(str(bag) + '.log').read_text()}


def test_sigint_finishes_a_valid_file_with_counts(recording):
    assert recording['code'] == 0, recording['log']
    bag = recording['bag']
    counts = json.loads((bag / 'counts.json').read_text())
    assert counts['complete'] is True
    sent = {('/' + t.lstrip('/')): n for t, n in recording['sent']['sent'].items()}
    got = {t: d['count'] for t, d in counts['topics'].items() if t in sent}
    assert got == sent  # nothing lost, the latched first flight_mode included
    assert 'wrote' in recording['log'] and '/joint_commands' in recording['log']
    from mcap.reader import make_reader
    with open(bag / 'bag_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()  # needs the summary and footer: SIGINT wrote them
    assert summary is not None and summary.statistics.message_count == counts['message_count']
    assert len(summary.chunk_indexes) > 1
    assert all(ci.compression == 'zstd' for ci in summary.chunk_indexes)


def test_layout_schemas_and_qos_as_rosbag2(recording):
    bag = recording['bag']
    from mcap.reader import make_reader
    with open(bag / 'bag_0.mcap', 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == 'ros2'
    channels = {c.topic: c for c in summary.channels.values()}
    for topic, type_name in STACK_TYPES.items():
        ch = channels[topic]
        schema = summary.schemas[ch.schema_id]
        assert (ch.message_encoding, schema.name, schema.encoding) == (
            'cdr', type_name, 'ros2msg')
        assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
    odom_schema = summary.schemas[channels['/odom'].schema_id].data.decode()
    assert '\n' + '=' * 80 + '\nMSG: geometry_msgs/msg/PoseWithCovariance\n' in odom_schema
    assert odom_schema.count('MSG: std_msgs/msg/Header') == 1
    qos = {t: yaml.safe_load(channels[t].metadata['offered_qos_profiles'])[0]
           for t in ('/clock', '/odom', '/flight_mode', '/joint_commands')}
    assert qos['/clock']['reliability'] == 'best_effort'
    assert qos['/odom']['reliability'] == 'best_effort'
    assert qos['/flight_mode']['durability'] == 'transient_local'
    assert qos['/joint_commands']['reliability'] == 'reliable'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == ['bag_0.mcap']
    by_topic = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert by_topic['/joint_commands']['message_count'] == 200
    assert by_topic['/clock']['topic_metadata']['offered_qos_profiles'][0]['reliability'] \
        == 'best_effort'


def test_every_message_decodes_with_mcap_ros2_support(recording):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    seen = {}
    with open(recording['bag'] / 'bag_0.mcap', 'rb') as f:
        for schema, channel, message, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            seen.setdefault(channel.topic, []).append((message, msg))
    js = [m for _, m in seen['/joint_commands']]
    assert [m.position[0] for m in js] == [float(i) for i in range(200)]
    assert [m.data for _, m in seen['/flight_mode']] == ['gliding', 'flapping']
    assert seen['/cpg_state'][5][1].sync_errors_rad == pytest.approx([5e-3, 0.0, -5e-3])
    assert seen['/cpg_parameters'][7][1].frequency_hz == 12.0
    assert seen['/clock'][3][1].clock.nanosec == 3_000_000
    # publish_time = header stamp for stamped types; log_time = receive time (epoch)
    message = seen['/imu'][42][0]
    assert message.publish_time == 42_000_000
    assert abs(message.log_time * 1e-9 - time.time()) < 600


def test_recorded_bytes_are_the_exact_wire_form(recording):
    """rosbags refuses payloads whose size does not match the type (the 8-byte trap)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    n = 0
    with AnyReader([recording['bag']], default_typestore=store) as reader:
        assert {c.topic for c in reader.connections} >= set(STACK_TYPES)
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)  # raises on a size mismatch
            # the wire form is the minimal CDR padded to a multiple of 4 bytes
            exact = len(reader.typestore.serialize_cdr(msg, conn.msgtype))
            assert len(raw) % 4 == 0 and 0 <= len(raw) - exact <= 3, (conn.topic, len(raw))
            n += 1
    counts = json.loads((recording['bag'] / 'counts.json').read_text())
    assert n == counts['message_count']


def test_our_reader_on_the_recording(recording):
    tables = load(recording['bag'])
    js = tables['/joint_commands']
    assert js['position'].shape == (200, 6)
    assert js.columns['position'][0] == 'right_flap'
    assert js.t[10] == pytest.approx(0.010)
    assert tables['/odom']['pose.pose.position.x'][-1] == 199.0
    assert tables['/cpg_state'].columns['sync_errors_rad'] == [
        'right_flap->right_pitch', 'right_flap->left_flap', 'left_flap->left_pitch']
    assert tables['/clock']['clock'][1] == pytest.approx(0.001)
    assert tables['/late_topic']['data'][0] == 'late 0'


def test_late_topic_was_picked_up(recording):
    counts = json.loads((recording['bag'] / 'counts.json').read_text())
    assert counts['topics']['/late_topic']['count'] == 200
    assert 'recording /late_topic' in recording['log']


def test_sigkill_leaves_every_complete_chunk_readable(tmp_path):
    """SIGKILL mid-stream: the file has no summary, yet every complete chunk decodes."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory
    bag = tmp_path / 'killed'
    domain = 216
    rec = start_recorder(bag, domain, 'chunk_size:=8192', 'chunk_interval_s:=0.2',
                         'status_period_s:=0.2')
    pub = subprocess.Popen([sys.executable, str(PUBLISHER), '--out', str(tmp_path / 's.json'),
                            '--only', 'joint_commands', '--count', '6000', '--rate', '1000'],
                           env=ros_env(domain))
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # kill once a good part is recorded
            try:
                c = json.loads((bag / 'counts.json').read_text())
                if c['topics'].get('/joint_commands', {}).get('count', 0) > 1500:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.05)
        os.killpg(rec.pid, signal.SIGKILL)
        assert rec.wait(10) == -signal.SIGKILL
    finally:
        pub.kill()
        pub.wait(10)
    path = bag / 'killed_0.mcap'
    # independent check with mcap's StreamReader: count complete chunks and their messages
    chunks, in_chunks, error = 0, 0, None
    with open(path, 'rb') as f:
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    chunks += 1
        except Exception as exc:  # the cut end
            error = exc
    assert error is not None, 'a killed file should end in a cut record (no footer)'
    from mcap.records import Channel
    with open(path, 'rb') as f:
        positions, topic_of = [], {}
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    topic_of[record.id] = record.topic
                if isinstance(record, Message) and topic_of[record.channel_id] == \
                        '/joint_commands':
                    in_chunks += 1
                    positions.append(record)
        except Exception:
            pass
    assert chunks >= 5
    # every complete chunk decodes, and they hold a gapless prefix of what was published
    tables = load(bag)
    js = tables['/joint_commands']
    assert js.truncated
    assert len(js) == in_chunks >= 1000
    assert list(js['position'][:, 0]) == [float(i) for i in range(len(js))]
    decoder = DecoderFactory()
    from mcap.records import Schema
    schema_text = None
    with open(path, 'rb') as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Schema) and record.name == 'sensor_msgs/msg/JointState':
                    schema_text = record
        except Exception:
            pass
    dec = decoder.decoder_for('cdr', schema_text)
    assert dec(positions[-1].data).position[0] == float(len(js) - 1)
    # what is lost is at most the chunk in progress (8 KiB of ~160-byte messages)
    published_before_kill = json.loads((bag / 'counts.json').read_text())
    assert published_before_kill['complete'] is False


def test_misconfiguration_is_one_line(tmp_path):
    exe = resolve_executable('cpg_bringup', 'recorder_node')
    (tmp_path / 'busy').mkdir()
    (tmp_path / 'busy' / 'x').write_text('x')
    env = ros_env(217)
    for param, expect in ((f'output:={tmp_path / "busy"}', 'exists and is not empty'),
                          ("topic_pattern:='(['", 'not a valid regex'),
                          ('compression:=brotli', 'accepted are zstd, lz4, none'),
                          ('preset_topics:=[/x=foo/msg/Bar]', 'type foo/msg/Bar unavailable'),
                          ('preset_topics:=[/x]', 'expected topic=pkg/msg/Type')):
        out = tmp_path / 'o'
        argv = [str(exe), '--ros-args', '-p', param]
        if not param.startswith('output'):
            argv += ['-p', f'output:={out}_{len(param)}']
            assert not Path(f'{out}_{len(param)}').exists() or param.startswith('compression')
        r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=30)
        assert r.returncode == 2, (r.stdout, r.stderr)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith('recorder_node: error:'), r.stderr
        assert expect in lines[0]


def test_preset_topics_are_subscribed_before_any_publisher(tmp_path):
    bag = tmp_path / 'preset'
    domain = 218
    rec = start_recorder(bag, domain, 'preset_topics:=[/joint_commands=sensor_msgs/msg/'
                         'JointState, /odom=nav_msgs/msg/Odometry@best_effort, '
                         'flight_mode=std_msgs/msg/String@transient_local]')
    try:
        with GraphProbe(env=ros_env(domain)) as g:  # subscribed although nobody publishes
            for topic in ('/joint_commands', '/odom', '/flight_mode'):
                g.wait_for_subscription(topic, node='recorder', timeout=10)
        publish(domain, tmp_path / 'sent.json', '--count', '100', '--rate', '500',
                '--only', 'joint_commands', 'odom')
    finally:
        rec.send_signal(signal.SIGINT)
        assert rec.wait(20) == 0
    counts = json.loads((bag / 'counts.json').read_text())['topics']
    assert {t: counts[t]['count'] for t in ('/joint_commands', '/odom', '/flight_mode')} == {
        '/joint_commands': 100, '/odom': 100, '/flight_mode': 2}
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    offered = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
               for t in meta['topics_with_message_count']}
    assert offered['/odom'][0]['reliability'] == 'best_effort'  # learnt from the publisher
    from mcap.reader import make_reader
    with open(bag / 'preset_0.mcap', 'rb') as f:
        channels = {c.topic: c for c in make_reader(f).get_summary().channels.values()}
    assert yaml.safe_load(channels['/odom'].metadata['offered_qos_profiles'])[0][
        'reliability'] == 'best_effort'
