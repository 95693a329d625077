"""stamps and descriptors: the conversions and descriptors the three nodes share."""
from builtin_interfaces.msg import Duration, Time
from rcl_interfaces.msg import ParameterType

from cpg_node_common.descriptors import described, float_range, int_range
from cpg_node_common.stamps import ns_to_stamp, stamp_to_ns, stamp_to_s


def test_stamps_round_trip_in_integer_nanoseconds():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 30_000_000_001, 2 ** 31 * 10 ** 9 - 1):
        t = ns_to_stamp(ns)
        assert isinstance(t, Time) and 0 <= t.nanosec < 10 ** 9
        assert stamp_to_ns(t) == ns
    assert (ns_to_stamp(-1).sec, ns_to_stamp(-1).nanosec) == (-1, 999_999_999)
    assert stamp_to_ns(Duration(sec=2, nanosec=5)) == 2_000_000_005
    t = Time(sec=12, nanosec=340_000_000)
    assert stamp_to_s(t) == 12 + 1e-9 * 340_000_000


def test_descriptors():
    d = float_range('rate [Hz]', 0, 1e5, read_only=True)
    r = d.floating_point_range[0]
    assert (d.description, d.read_only, r.from_value, r.to_value, r.step) == (
        'rate [Hz]', True, 0.0, 1e5, 0.0)
    d = int_range('seed', 0, 2 ** 31 - 1)
    r = d.integer_range[0]
    assert (d.read_only, r.from_value, r.to_value, r.step) == (False, 0, 2 ** 31 - 1, 1)
    d = described('a file', read_only=True)
    assert d.read_only and not d.floating_point_range and not d.integer_range
    assert d.type == ParameterType.PARAMETER_NOT_SET
    assert described('x', ptype=ParameterType.PARAMETER_DOUBLE_ARRAY).type == \
        ParameterType.PARAMETER_DOUBLE_ARRAY
