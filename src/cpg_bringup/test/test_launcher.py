"""Tests of cpg_bringup.launcher with stand-in executables in a fake ament prefix."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cpg_bringup.launcher import (GraphProbe, LaunchError, Launcher, NodeDied, NodeSpec,
                                  recorder_spec, resolve_executable)

FIXTURES = Path(__file__).parent / 'fixtures'
STANDIN = FIXTURES / 'standin_node.py'


@pytest.fixture
def prefix(tmp_path, monkeypatch):
    """A fake install prefix with package ``fakepkg`` and executable ``standin``."""
    root = tmp_path / 'prefix'
    (root / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (root / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'fakepkg').touch()
    (root / 'lib' / 'fakepkg').mkdir(parents=True)
    exe = root / 'lib' / 'fakepkg' / 'standin'
    exe.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{STANDIN}" "$@"\n')
    exe.chmod(0o755)
    monkeypatch.setenv('AMENT_PREFIX_PATH',
                       f'{root}{os.pathsep}{os.environ.get("AMENT_PREFIX_PATH", "")}')
    return root


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_resolve_executable_finds_it_and_errors_are_one_line(prefix):
    assert resolve_executable('fakepkg', 'standin') == prefix / 'lib' / 'fakepkg' / 'standin'
    with pytest.raises(LaunchError) as err:
        resolve_executable('not_a_pkg', 'x')
    assert str(err.value) == 'package not_a_pkg is not built: run `make build`'
    with pytest.raises(LaunchError) as err:
        resolve_executable('fakepkg', 'nope')
    assert 'has no executable nope' in str(err.value) and 'standin' in str(err.value)
    assert '\n' not in str(err.value)


def test_argv_of_a_spec(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('x: {ros__parameters: {a: 1}}\n')
    spec = NodeSpec('pkg', 'exe', name='sim', params_files=[str(params)],
                    parameters={'use_sim_time': True, 'rate': 2.5, 'out': 'a:b'},
                    remaps={'odom': 'odom2'}, ros_args=['--log-level', 'warn'])
    argv = spec.argv(Path('/x/exe'))
    assert argv == ['/x/exe', '--ros-args', '-r', '__node:=sim', '--params-file', str(params),
                    '-p', 'use_sim_time:=true', '-p', 'rate:=2.5', '-p', "out:='a:b'",
                    '-r', 'odom:=odom2', '--log-level', 'warn']
    with pytest.raises(LaunchError, match='does not exist'):
        NodeSpec('pkg', 'exe', params_files=['/no/such.yaml']).argv(Path('/x/exe'))


def test_node_that_exits_with_code_3_is_named_with_its_log(prefix, tmp_path):
    with Launcher(tmp_path / 'run', env={'ROS_DOMAIN_ID': '211',
                                         'STANDIN_EXTRA': 'yes'}) as launcher:
        launcher.start(NodeSpec('fakepkg', 'standin', name='doomed',
                                args=['--exit-after', '1', '--code', '3']))
        launcher.start(NodeSpec('fakepkg', 'standin', name='healthy'))
        t0 = time.monotonic()
        with pytest.raises(NodeDied) as err:
            launcher.wait_until(lambda: False, timeout=10, description='never')
        assert 0.8 < time.monotonic() - t0 < 5
        died = err.value
        assert died.name == 'doomed' and died.exit_code == 3
        assert died.log_path == tmp_path / 'run' / 'logs' / 'doomed.log'
        assert 'doomed' in str(died) and 'code 3' in str(died) and str(died.log_path) in str(died)
        assert 'exiting with code 3' in str(died)  # the last log line
        launcher.check()  # reported once only; the healthy one is still running
        assert launcher.running() == ['healthy']
    log = (tmp_path / 'run' / 'logs' / 'healthy.log').read_text()
    assert 'ROS_DOMAIN_ID=211' in log and 'RANGE=LOCALHOST' in log and 'EXTRA=yes' in log
    assert "argv=['--ros-args', '-r', '__node:=healthy']" in log


def test_stop_all_order_and_escalation(prefix, tmp_path):
    marker = tmp_path / 'marker.txt'
    with Launcher(tmp_path / 'run', sigint_timeout_s=0.5, sigterm_timeout_s=0.5) as launcher:
        rec = launcher.start(NodeSpec('fakepkg', 'standin', name='recorder', stop_order=100,
                                      args=['--marker', str(marker)]))
        a = launcher.start(NodeSpec('fakepkg', 'standin', name='a',
                                    args=['--marker', str(marker)]))
        stubborn = launcher.start(NodeSpec('fakepkg', 'standin', name='stubborn',
                                           args=['--marker', str(marker), '--ignore-sigint',
                                                 '--ignore-sigterm']))
        launcher.wait_until(lambda: marker.exists()
                            and marker.read_text().count('STARTED') == 3, 10, 'start')
        codes = launcher.stop_all()
    assert codes == {'recorder': 0, 'a': 0, 'stubborn': -signal.SIGKILL}
    events = [line.split() for line in marker.read_text().splitlines()]
    by_pid = {}
    for kind, t, pid in events:
        by_pid.setdefault(int(pid), []).append((kind, float(t)))
    assert [k for k, _ in by_pid[stubborn.popen.pid]] == ['STARTED', 'SIGINT', 'SIGTERM']
    assert [k for k, _ in by_pid[a.popen.pid]] == ['STARTED', 'SIGINT']
    # the recorder (stop_order 100) is asked only once the others are gone
    assert by_pid[rec.popen.pid][1][1] > by_pid[stubborn.popen.pid][2][1]
    assert 'sending SIGKILL' in (tmp_path / 'run' / 'logs' / 'stubborn.log').read_text()
    for p in (rec, a, stubborn):
        assert not _alive(p.popen.pid)


def test_unbuilt_package_raises_one_line(prefix, tmp_path):
    with Launcher(tmp_path / 'run') as launcher:
        with pytest.raises(LaunchError,
                           match=r'^package cpg_nothing is not built: run `make build`$'):
            launcher.start(NodeSpec('cpg_nothing', 'node'))


def test_ctrl_c_in_the_parent_stops_every_node(prefix, tmp_path):
    marker = tmp_path / 'marker.txt'
    script = tmp_path / 'parent.py'
    script.write_text(textwrap.dedent(f"""
        import sys, time
        from cpg_bringup.launcher import Launcher, NodeSpec
        with Launcher({str(tmp_path / 'run')!r}) as launcher:
            for name in ('one', 'two'):
                launcher.start(NodeSpec('fakepkg', 'standin', name=name,
                                        args=['--marker', {str(marker)!r}]))
            launcher.wait_until(lambda: open({str(marker)!r}).read().count('STARTED') == 2
                                if __import__('os').path.exists({str(marker)!r}) else False,
                                10, 'start')
            print('ready', *[p.popen.pid for p in launcher.procs.values()], flush=True)
            while True:
                launcher.check()
                time.sleep(0.05)
    """))
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    line = parent.stdout.readline().split()
    assert line[0] == 'ready', line
    pids = [int(p) for p in line[1:]]
    # Ctrl-C in a terminal goes to the foreground group, i.e. the parent; the nodes live in
    # their own groups, and the launcher must stop them itself.
    parent.send_signal(signal.SIGINT)
    assert parent.wait(20) != 0
    text = marker.read_text()
    assert text.count('SIGINT') == 2
    assert not any(_alive(p) for p in pids)
    assert {p.name for p in (tmp_path / 'run' / 'logs').iterdir()} == {'one.log', 'two.log'}


def test_sigterm_to_the_parent_stops_every_node(prefix, tmp_path):
    marker = tmp_path / 'marker.txt'
    script = tmp_path / 'parent.py'
    script.write_text(textwrap.dedent(f"""
        import time
        from cpg_bringup.launcher import Launcher, NodeSpec
        with Launcher({str(tmp_path / 'run')!r}) as launcher:
            p = launcher.start(NodeSpec('fakepkg', 'standin', name='one',
                                        args=['--marker', {str(marker)!r}]))
            print('ready', p.popen.pid, flush=True)
            while True:
                time.sleep(0.05)
    """))
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    line = parent.stdout.readline().split()
    time.sleep(0.5)
    parent.terminate()
    parent.wait(20)
    assert 'SIGINT' in marker.read_text()
    assert not _alive(int(line[1]))


def test_graph_probe_sees_a_node_and_its_topic(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID='212', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    talker = tmp_path / 'talker.py'
    talker.write_text(textwrap.dedent("""
        import rclpy
        from std_msgs.msg import String
        rclpy.init()
        node = rclpy.create_node('talker')
        pub = node.create_publisher(String, 'chatter', 10)
        node.create_subscription(String, 'listen_here', lambda m: None, 10)
        node.create_timer(0.1, lambda: pub.publish(String(data='x')))
        try:
            rclpy.spin(node)
        except BaseException:
            pass
    """))
    with Launcher(tmp_path / 'run', env={'ROS_DOMAIN_ID': '212'}) as launcher:
        launcher.start(NodeSpec('none', 'talker', name='talker', set_node_name=False,
                                command=[sys.executable, str(talker)]))
        with GraphProbe(env=env) as g:
            g.wait_for_node('/talker', timeout=15, check=launcher.check)
            g.wait_for_topic('/chatter', timeout=10, check=launcher.check)
            g.wait_for_subscription('/listen_here', node='talker', timeout=10)
            assert 'std_msgs/msg/String' in g.topics()['/chatter']
            with pytest.raises(TimeoutError, match='domain 212'):
                g.wait_for_node('/nobody', timeout=0.3)
        with launcher.graph() as g2:
            g2.wait_for_node('talker', timeout=15)


def test_recorder_through_the_launcher_stops_last_with_a_valid_bag(tmp_path):
    """The installed recorder, started with recorder_spec, records a stand-in talker."""
    from cpg_bringup.recording.reader import counts, load
    talker = tmp_path / 'talker.py'
    talker.write_text(textwrap.dedent("""
        import rclpy
        from rclpy.qos import qos_profile_sensor_data
        from std_msgs.msg import String
        from sensor_msgs.msg import Imu
        rclpy.init()
        node = rclpy.create_node('talker')
        pub = node.create_publisher(Imu, 'imu', qos_profile_sensor_data)
        mode = node.create_publisher(String, 'note', 10)
        n = [0]
        def tick():  # a volatile publisher's samples reach only matched subscriptions
            if pub.get_subscription_count() == 0:
                return
            m = Imu(); m.angular_velocity.x = float(n[0]); pub.publish(m); n[0] += 1
        node.create_timer(0.01, tick)
        try:
            rclpy.spin(node)
        except BaseException:
            pass
        finally:
            print('sent', n[0], flush=True)
    """))
    run = tmp_path / 'run'
    with Launcher(run, env={'ROS_DOMAIN_ID': '213'}) as launcher:
        launcher.start(recorder_spec(run / 'recording',
                                     preset_topics=['/imu=sensor_msgs/msg/Imu@best_effort']))
        with launcher.graph() as g:
            g.wait_for_subscription('/imu', node='recorder', timeout=15, check=launcher.check)
            launcher.start(NodeSpec('none', 'talker', name='talker', set_node_name=False,
                                    command=[sys.executable, str(talker)]))
            g.wait_for_topic('/imu', timeout=15, check=launcher.check)
        time.sleep(1.0)
        codes = launcher.stop_all()
    assert codes == {'talker': 0, 'recorder': 0}
    sent = int((run / 'logs' / 'talker.log').read_text().split('sent')[-1].split()[0])
    assert sent > 50
    assert counts(run / 'recording')['/imu'] == sent  # stopped last: it has the end too
    imu = load(run / 'recording')['/imu']
    assert list(imu['angular_velocity.x']) == [float(i) for i in range(sent)]
