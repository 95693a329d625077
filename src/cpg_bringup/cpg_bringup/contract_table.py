"""docs/faults.md's input-contract tables, generated from the contracts the nodes enforce.

    python -m cpg_bringup.contract_table            # rewrite the tables in docs/faults.md
    python -m cpg_bringup.contract_table --check    # exit 1 if they are out of date

The tables sit between the markers below; everything else in the file is left alone.
Each row is a :class:`cpg_node_common.contract.Rule` of an edge's contract
(`cpg_network.contract`, `cpg_flight_sim.contract`, `cpg_controller.contract`,
`cpg_node_common.clock_guard`), the objects the nodes check their inputs with.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

from cpg_controller import contract as controller_contract
from cpg_flight_sim import contract as sim_contract
from cpg_network import contract as cpg_contract
from cpg_node_common import clock_guard

BEGIN = '<!-- contract-table:begin (python -m cpg_bringup.contract_table) -->'
END = '<!-- contract-table:end -->'
EDGES = (cpg_contract.CPG_PARAMETERS, sim_contract.JOINT_COMMANDS, sim_contract.JOINT_TRAJECTORY,
         controller_contract.ODOM, clock_guard.CLOCK)


def tables() -> str:
    return '\n'.join([e.markdown() for e in EDGES] + [parameter_tables()])


def _range(d) -> str:
    if d.floating_point_range:
        r = d.floating_point_range[0]
        return f'{r.from_value:.6g} to {r.to_value:.6g}'
    if d.integer_range:
        r = d.integer_range[0]
        return f'{r.from_value} to {r.to_value}'
    return ''


def parameter_tables() -> str:
    """Every declared parameter of the three nodes: type, range, read-only, from the
    descriptors the nodes declare (rclpy refuses a value outside them before the node's
    own on-set check, which refuses what the description says, with the reason)."""
    import rclpy
    from rclpy.parameter import Parameter

    from cpg_controller.node import FlightControllerNode
    from cpg_flight_sim.node import FlightSimNode
    from cpg_network.node import CpgNetworkNode
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=228)
    out = ['### Parameters (SetParameters) of the three nodes', '',
           'From the descriptors the nodes declare: a value of another type or outside the '
           'range is refused by rclpy, everything else by the node\'s on-set check with the '
           'reason; a refused set changes nothing. Read-only: refused at any time; '
           '"while flying": the node refuses it once the flight has started.', '']
    try:
        for cls, extra in ((FlightSimNode, []), (CpgNetworkNode, []),
                           (FlightControllerNode, [])):
            node = cls(context=ctx, parameter_overrides=extra)
            try:
                names = sorted(n for n in node._parameters if n != 'use_sim_time')
                descs = node.describe_parameters(names)
                out += [f'#### {node.get_name()}', '',
                        '| parameter | type | accepted | read-only | what |',
                        '| --- | --- | --- | --- | --- |']
                rebuild = getattr(node, 'REBUILD_NAMES', set())
                for n, d in zip(names, descs):
                    ptype = Parameter.Type(d.type).name.lower()
                    ro = 'yes' if d.read_only else ('while flying' if n in rebuild else '')
                    text = d.description.replace('|', r'\|').replace('\n', ' ')
                    out.append(f'| `{n}` | {ptype} | {_range(d)} | {ro} | {text} |')
                out.append('')
            finally:
                node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return '\n'.join(out)


def default_doc() -> pathlib.Path:
    here = pathlib.Path(__file__).resolve()
    for parent in here.parents:
        if (parent / 'docs' / 'faults.md').is_file():
            return parent / 'docs' / 'faults.md'
    raise SystemExit('contract_table: docs/faults.md not found above ' + str(here))


def render(text: str) -> str:
    if BEGIN not in text or END not in text:
        raise SystemExit(f'contract_table: the markers {BEGIN!r} and {END!r} are missing')
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f'{head}{BEGIN}\n\n{tables()}\n{END}{tail}'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--doc', type=pathlib.Path, default=None, help='default: docs/faults.md')
    ap.add_argument('--check', action='store_true', help='exit 1 if the tables are stale')
    a = ap.parse_args(argv)
    doc = a.doc or default_doc()
    text = doc.read_text()
    new = render(text)
    if a.check:
        if new != text:
            print(f'{doc}: the contract tables are out of date; run python -m '
                  'cpg_bringup.contract_table', file=sys.stderr)
            return 1
        return 0
    doc.write_text(new)
    print(f'{doc}: {len(EDGES)} contract tables written')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
