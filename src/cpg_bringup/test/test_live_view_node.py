"""live_view in process: bad input and bad settings are refused or survived, never a crash."""
import os
import time

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
DOMAIN_ID = 205

import rclpy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from cpg_bringup.live_view import LiveViewNode  # noqa: E402


@pytest.fixture
def ctx():
    c = rclpy.context.Context()
    rclpy.init(context=c, domain_id=DOMAIN_ID)
    yield c
    rclpy.try_shutdown(context=c)


def _spin(ex, seconds, until=lambda: False):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
        if until():
            return True
    return False


def test_a_port_in_use_is_one_clear_error(ctx):
    first = LiveViewNode(context=ctx, parameter_overrides=[Parameter('port', value=0)])
    try:
        assert first.port > 0 and first.url == f'ws://127.0.0.1:{first.port}'
        with pytest.raises(ValueError, match=f'cannot serve on 127.0.0.1:{first.port}'):
            LiveViewNode(context=ctx, parameter_overrides=[Parameter('port', value=first.port)])
    finally:
        first.close()
        first.destroy_node()


def test_garbage_on_the_topics_is_survived_and_settings_are_checked(ctx):
    view = LiveViewNode(context=ctx, parameter_overrides=[
        Parameter('port', value=0), Parameter('discovery_period_s', value=0.1)])
    probe = rclpy.create_node('garbage', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(view)
    ex.add_node(probe)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [probe.create_publisher(Odometry, 'odom', qos),
            probe.create_publisher(TFMessage, '/tf', qos)]
    try:
        assert _spin(ex, 10.0, lambda: all(p.get_subscription_count() > 0 for p in pubs))
        ticks = view.ticks
        for _ in range(20):
            for p in pubs:
                p.publish(b'\x00\x01\x00\x00' + b'\xff' * 7)    # not an Odometry/TFMessage
            _spin(ex, 0.05)
        good = Odometry()
        good.header.frame_id = 'odom'
        pubs[0].publish(good)
        assert _spin(ex, 5.0, lambda: view.sent.get('/odom', 0) >= 2)
        assert view.ticks > ticks                   # still displaying
        # settings outside their declared range are refused with a reason
        res = view.set_parameters([Parameter('display_rate_hz', value=1000.0)])
        assert not res[0].successful
        res = view.set_parameters([Parameter('display_rate_hz', value=30.0)])
        assert res[0].successful
        ticks = view.ticks
        _spin(ex, 1.0)
        assert 10 <= view.ticks - ticks <= 45        # ~30 Hz now (wall clock, loose)
    finally:
        ex.shutdown()
        probe.destroy_node()
        view.close()
        view.destroy_node()


def test_live_view_is_installed_where_ros2_run_finds_it_and_make_run_checks_its_options():
    import pathlib
    import subprocess
    import sys
    root = pathlib.Path(__file__).resolve().parents[3]
    exe = root / 'install' / 'cpg_bringup' / 'lib' / 'cpg_bringup' / 'live_view'
    assert exe.exists() and os.access(exe, os.X_OK), f'{exe} missing: run make build'
    for args, why in ((['--slow-motion', '0.1'], 'together with --live'),
                      (['--live', '--slow-motion', '2'], 'in (0, 1]'),
                      (['--live', '--live-port', '70000'], 'a TCP port is 1-65535')):
        proc = subprocess.run([sys.executable, '-m', 'cpg_bringup.main_job', *args],
                              capture_output=True, text=True, timeout=60, cwd=root)
        assert proc.returncode == 2 and why in proc.stderr, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1          # one line
