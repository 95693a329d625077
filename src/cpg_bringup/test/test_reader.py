"""The bag writer and the reader without a ROS graph: tables, columns, splits, truncation, CLI."""
import csv
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.serialization import serialize_message

from cpg_bringup.recording import msgdefs
from cpg_bringup.recording.bag import BagWriter
from cpg_bringup.recording.reader import info, load, main

sys.path.insert(0, str(Path(__file__).parent / 'fixtures'))
import publish_all_types as fx  # noqa: E402

TOPICS = ['joint_commands', 'odom', 'imu', 'aero_wrench', '/clock', '/diagnostics',
          'cpg_parameters', 'cpg_state', 'path', 'wingtip']
N = 50


def _type_of(msg):
    mod = type(msg).__module__.split('.')[0]
    return f'{mod}/msg/{type(msg).__name__}'


def write_bag(bag, n=N, **kw):
    w = BagWriter(bag, **kw)
    for i in range(n):
        for t in TOPICS:
            msg = fx.make(t, i)
            topic = '/' + t.lstrip('/')
            w.add_topic(topic, _type_of(msg), [])
            w.write(topic, serialize_message(msg), 1_700_000_000_000_000_000 + i * 1_000_000,
                    i * 1_000_000)
    w.close()
    return w


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('reader') / 'bag'
    write_bag(path)
    return path


def test_full_definitions_are_found_for_every_stack_type():
    for t in ('cpg_interfaces/msg/CpgParameters', 'cpg_interfaces/msg/CpgState',
              'nav_msgs/msg/Odometry', 'diagnostic_msgs/msg/DiagnosticArray'):
        text = msgdefs.full_definition(t)
        assert 'MSG: builtin_interfaces/msg/Time' in text
    text = msgdefs.full_definition('diagnostic_msgs/msg/DiagnosticArray')
    order = [ln for ln in text.splitlines() if ln.startswith('MSG: ')]
    assert order == ['MSG: std_msgs/msg/Header', 'MSG: diagnostic_msgs/msg/DiagnosticStatus',
                     'MSG: builtin_interfaces/msg/Time', 'MSG: diagnostic_msgs/msg/KeyValue']
    with pytest.raises(LookupError, match='no_pkg/msg/X.msg'):
        msgdefs.full_definition('no_pkg/msg/X')


def test_tables_of_every_stack_type(bag):
    tables = load(bag)
    assert set(tables) == {'/' + t.lstrip('/') for t in TOPICS}
    assert all(len(tab) == N for tab in tables.values())
    js = tables['/joint_commands']
    assert js['position'].shape == (N, 6) and js.columns['position'] == fx.JOINTS
    assert js.column('position', 'right_pitch')[3] == pytest.approx(3.1)
    np.testing.assert_allclose(js.t, np.arange(N) * 1e-3)
    np.testing.assert_allclose(js.log_time - js.log_time[0], np.arange(N) * 1e-3, atol=1e-6)
    odom = tables['/odom']
    assert odom['pose.pose.position.x'][7] == 7.0
    assert odom['pose.covariance'].shape == (N, 36) and odom['pose.covariance'][0, 0] == 1e-3
    assert odom['child_frame_id'][0] == 'base_link' and odom['header.frame_id'][0] == 'odom'
    assert tables['/imu']['linear_acceleration.z'][0] == pytest.approx(9.81)
    assert tables['/aero_wrench']['wrench.force.z'][9] == 9.0
    np.testing.assert_allclose(tables['/clock']['clock'], np.arange(N) * 1e-3)
    diag = tables['/diagnostics']
    assert diag['status.level'].shape == (N, 1) and diag['status.level'][0, 0] == 1
    assert diag['status.message'][4] == ['m4']
    par = tables['/cpg_parameters']
    assert par.columns['amplitudes_rad'] == fx.JOINTS
    assert par.columns['phase_offsets_rad'] == ['right_flap->right_pitch',
                                                'right_flap->left_flap']
    assert par.column('phase_offsets_rad', 'right_flap->left_flap')[5] == 5.0
    assert par['frequency_hz'][2] == 7.0
    st = tables['/cpg_state']
    assert st['x'].shape == (N, 6) and st.columns['x'] == fx.JOINTS
    assert st.column('sync_errors_rad', 'left_flap->left_pitch')[10] == pytest.approx(-0.01)
    path = tables['/path']
    assert path['poses.position.y'].shape == (N, 3)
    np.testing.assert_array_equal(path['poses.position.y'][0], [0.0, 1.0, 2.0])
    assert tables['/wingtip']['point.x'][3] == 3.0


def test_rows_are_aligned_by_name_and_empty_arrays_are_nan(tmp_path):
    from cpg_interfaces.msg import CpgParameters
    from sensor_msgs.msg import JointState
    w = BagWriter(tmp_path / 'b')
    w.add_topic('/js', 'sensor_msgs/msg/JointState', [])
    w.add_topic('/p', 'cpg_interfaces/msg/CpgParameters', [])
    w.write('/js', serialize_message(JointState(name=['a', 'b'], position=[1.0, 2.0])), 1, 1)
    w.write('/js', serialize_message(JointState(name=['b', 'a'], position=[20.0, 10.0])), 2, 2)
    w.write('/js', serialize_message(JointState(name=['c'], position=[3.0])), 3, 3)
    w.write('/p', serialize_message(CpgParameters(joint_names=['a'], amplitudes_rad=[0.5])),
            1, 1)
    w.write('/p', serialize_message(CpgParameters()), 2, 2)  # empty: unchanged
    w.close()
    t = load(tmp_path / 'b')
    js = t['/js']
    assert js.columns['position'] == ['a', 'b', 'c']
    np.testing.assert_array_equal(js['position'][:2], [[1, 2, np.nan], [10, 20, np.nan]])
    assert js['position'][2, 2] == 3.0
    p = t['/p']
    assert p.columns['amplitudes_rad'] == ['a']
    assert p['amplitudes_rad'][0, 0] == 0.5 and np.isnan(p['amplitudes_rad'][1, 0])


def test_split_by_size_and_by_duration(tmp_path):
    w = write_bag(tmp_path / 'sized', n=200, max_bag_size=30_000, chunk_size=4096)
    assert len(w.files) > 2
    meta = yaml.safe_load((tmp_path / 'sized' / 'metadata.yaml').read_text())
    files = meta['rosbag2_bagfile_information']['relative_file_paths']
    assert files == [f'sized_{i}.mcap' for i in range(len(files))]
    assert sum(f['message_count'] for f in meta['rosbag2_bagfile_information']['files']) \
        == 200 * len(TOPICS)
    from mcap.reader import make_reader
    for f in files:  # each split file is complete on its own (summary, schemas, channels)
        with open(tmp_path / 'sized' / f, 'rb') as fh:
            assert make_reader(fh).get_summary().statistics.message_count > 0
    js = load(tmp_path / 'sized')['/joint_commands']
    np.testing.assert_array_equal(js['position'][:, 0], np.arange(200))
    w = write_bag(tmp_path / 'timed', n=200, max_bag_duration_s=0.05)
    assert len(w.files) == 4  # 200 ms of log time in 50 ms files
    assert len(load(tmp_path / 'timed')['/odom']) == 200


def test_truncated_file_reads_its_complete_chunks(tmp_path):
    write_bag(tmp_path / 'full', n=400, chunk_size=4096)
    src = tmp_path / 'full' / 'full_0.mcap'
    cut = tmp_path / 'cut'
    cut.mkdir()
    data = src.read_bytes()
    (cut / 'cut_0.mcap').write_bytes(data[:len(data) * 2 // 3])
    tab = load(cut)['/joint_commands']
    assert tab.truncated and 100 < len(tab) < 400
    np.testing.assert_array_equal(tab['position'][:, 0], np.arange(len(tab)))
    assert not load(tmp_path / 'full')['/joint_commands'].truncated


def test_cli_summary_and_csv(bag, tmp_path, capsys):
    assert main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'Messages:          500' in out
    assert '/cpg_state' in out and 'cpg_interfaces/msg/CpgState' in out
    assert info(bag)['topics']['/odom']['count'] == N
    csv_path = tmp_path / 'js.csv'
    assert main([str(bag), '--topic', '/joint_commands', '--csv', str(csv_path)]) == 0
    rows = list(csv.reader(csv_path.open()))
    assert rows[0][:3] == ['t', 'log_time', 'header.stamp']
    assert 'position[right_flap]' in rows[0] and len(rows) == N + 1
    assert float(rows[5][rows[0].index('position[right_flap]')]) == 4.0
    assert main([str(bag), '--topic', '/nope', '--csv']) == 2
    assert 'no messages on /nope' in capsys.readouterr().err
    assert main([str(tmp_path / 'nothing')]) == 2


def test_writer_refuses_a_used_directory(tmp_path):
    (tmp_path / 'x').mkdir()
    (tmp_path / 'x' / 'f').write_text('')
    with pytest.raises(FileExistsError, match='not empty'):
        BagWriter(tmp_path / 'x')
    shutil.rmtree(tmp_path / 'x')


def test_cache_is_used_and_invalidated(tmp_path, monkeypatch):
    monkeypatch.setenv('CPG_CACHE_DIR', str(tmp_path / 'cache'))
    bag = tmp_path / 'c'
    write_bag(bag, n=20)
    before = sorted(p.name for p in bag.iterdir())
    first = load(bag)
    # the decoded tables are kept in the cache folder, the recording is left as written
    assert len(list((tmp_path / 'cache').glob('*.pkl.zst'))) == 1
    assert sorted(p.name for p in bag.iterdir()) == before
    again = load(bag)
    np.testing.assert_array_equal(again['/odom']['pose.pose.position.x'],
                                  first['/odom']['pose.pose.position.x'])
    assert list(load(bag, topics=['/imu'])) == ['/imu']
    # the MCAP file changes (here: cut): the cache is not used
    f = bag / 'c_0.mcap'
    data = f.read_bytes()
    f.write_bytes(data[:len(data) // 2])
    cut = load(bag)
    assert cut['/joint_commands'].truncated  # decoded again (the cached table was not)
    assert len(load(bag, cache=False)['/joint_commands']) == len(cut['/joint_commands'])
