"""`cpg_param`: list, get and set a running node's parameters (what `ros2 param` does).

There is no `ros2` command in a PyPI install, so this talks to the nodes' standard
parameter services (rcl_interfaces/srv/*) directly:

    cpg_param list flight_controller                 # names, values, descriptions
    cpg_param get  flight_controller k_phi roll_ref_deg
    cpg_param set  flight_controller roll_ref_deg 20 yaw_damping false
    cpg_param set  cpg_network frequency_hz 9.5 amplitude_deg.right_flap 45

Values are parsed as YAML scalars (20 -> double or integer as the parameter's type
wants, true/false, [1, 2, 3], strings). A refused set prints the node's reason and
exits 1; the node keeps its last good value.
"""
from __future__ import annotations

import argparse
import os
import sys

import yaml

TIMEOUT_S = 10.0


def _value(param_value):
    """The Python value of an rcl_interfaces/ParameterValue."""
    from rclpy.parameter import parameter_value_to_python
    return parameter_value_to_python(param_value)


def _coerce(text: str, current):
    """`text` parsed as YAML, converted to the type of `current` where it is a number."""
    value = yaml.safe_load(text)
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(current, list) and current and isinstance(current[0], float) \
            and isinstance(value, list):
        return [float(v) for v in value]
    return value


class _Client:
    def __init__(self, node_name: str, timeout_s: float = TIMEOUT_S):
        from rclpy.parameter_client import AsyncParameterClient

        from .private_node import PrivateNode
        self._private = PrivateNode(f'cpg_param_{os.getpid()}')
        self.target = node_name if node_name.startswith('/') else '/' + node_name
        self.client = AsyncParameterClient(self._private.node, self.target)
        self.timeout_s = timeout_s
        if not self.client.wait_for_services(timeout_sec=timeout_s):
            self.close()
            raise SystemExit(f'cpg_param: node {self.target} not found in ROS_DOMAIN_ID='
                             f'{os.environ.get("ROS_DOMAIN_ID", "0")} within {timeout_s:g} s; '
                             'is it running (and is env.sh sourced in this shell)?')

    def call(self, future):
        if not self._private.spin_until(future, self.timeout_s):
            raise SystemExit(f'cpg_param: {self.target} did not answer within '
                             f'{self.timeout_s:g} s')
        return future.result()

    def close(self):
        self._private.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cpg_param', description=__doc__.split('\n')[0],
                                 epilog=__doc__.split('\n', 2)[2],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--timeout', type=float, default=TIMEOUT_S,
                    help=f'seconds to wait for the node (default {TIMEOUT_S:g})')
    sub = ap.add_subparsers(dest='verb', required=True)
    p_list = sub.add_parser('list', help='every parameter with value and description')
    p_list.add_argument('node')
    p_get = sub.add_parser('get', help='values of the named parameters')
    p_get.add_argument('node')
    p_get.add_argument('names', nargs='+')
    p_set = sub.add_parser('set', help='set NAME VALUE pairs at once (atomically)')
    p_set.add_argument('node')
    p_set.add_argument('pairs', nargs='+', metavar='NAME VALUE')
    a = ap.parse_args(argv)
    if a.verb == 'set' and len(a.pairs) % 2:
        ap.error('set takes NAME VALUE pairs')
    from rclpy.parameter import Parameter
    client = _Client(a.node, a.timeout)
    try:
        if a.verb == 'list':
            names = client.call(client.client.list_parameters()).result.names
            values = client.call(client.client.get_parameters(names)).values
            descs = client.call(client.client.describe_parameters(names)).descriptors
            for name, v, d in sorted(zip(names, values, descs)):
                ro = ' (read-only)' if d.read_only else ''
                print(f'{name} = {_value(v)!r}{ro}  # {d.description}')
            return 0
        if a.verb == 'get':
            values = list(client.call(client.client.get_parameters(a.names)).values)
            values += [None] * (len(a.names) - len(values))
            missing = 0
            for name, v in zip(a.names, values):
                value = None if v is None else _value(v)
                if value is None:
                    missing += 1
                    print(f'cpg_param: {client.target} has no parameter {name!r}',
                          file=sys.stderr)
                else:
                    print(f'{name} = {value!r}')
            return 1 if missing else 0
        names = a.pairs[0::2]
        values = list(client.call(client.client.get_parameters(names)).values)
        current = [_value(v) for v in values] + [None] * (len(names) - len(values))
        for name, value in zip(names, current):
            if value is None:
                print(f'cpg_param: {client.target} has no parameter {name!r}; '
                      f'`cpg_param list {a.node}` lists them', file=sys.stderr)
                return 1
        params = [Parameter(n, value=_coerce(t, c)) for n, t, c in
                  zip(names, a.pairs[1::2], current)]
        result = client.call(client.client.set_parameters_atomically(params)).result
        if not result.successful:
            print(f'cpg_param: {client.target} refused the change: {result.reason}',
                  file=sys.stderr)
            return 1
        for p in params:
            print(f'{p.name} = {p.value!r}')
        return 0
    finally:
        client.close()


if __name__ == '__main__':
    sys.exit(main())
