"""cpg_bringup.pingpong: the bare rclpy round trip runs between two processes and reports."""
import pytest

from cpg_bringup.pingpong import measure_roundtrip


@pytest.mark.parametrize('executor', ['single', 'events'])
def test_roundtrip_figures(executor):
    r = measure_roundtrip(n=100, warmup=20, executor=executor, domain_id=221 + (
        executor == 'events'))
    assert r['n'] == 100 and r['lost'] == 0
    assert 0 < r['min_us'] <= r['median_us'] <= r['p99_us'] <= r['max_us']
    print(f"{executor}: median {r['median_us']:.0f} us, p99 {r['p99_us']:.0f} us")
