"""Every controller setting documents itself once, in its `ControllerSettings` field
(metadata: doc, unit, accepted range), and flight_controller_node declares its parameters
from that: the description holds the doc and the unit, the range is the field's (in
degrees for `<name>_deg`). The node in process, a fresh rclpy Context (ROS_DOMAIN_ID 229).
"""
import dataclasses
import math
import os

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
DOMAIN_ID = 229

import rclpy  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from cpg_controller.controller import (ANGLE_FIELDS, ControllerSettings,  # noqa: E402
                                       people_docs, to_people)
from cpg_controller.node import SETPOINT_PARAMS, FlightControllerNode  # noqa: E402

PARAM_OF = {people: param for param, people in SETPOINT_PARAMS.items() if people != 'mode'}


@pytest.fixture(scope='module')
def node():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    n = FlightControllerNode(context=ctx)
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_every_field_has_a_doc_a_unit_and_numbers_a_range_holding_the_default():
    defaults = ControllerSettings()
    for f in dataclasses.fields(ControllerSettings):
        m = f.metadata
        assert isinstance(m.get('doc'), str) and m['doc'].strip(), f'{f.name}: no doc'
        assert isinstance(m.get('unit'), str) and m['unit'].strip(), f'{f.name}: no unit'
        value = getattr(defaults, f.name)
        if isinstance(value, float):
            lo, hi = m['range']
            assert lo < hi and lo <= value <= hi, (f.name, m['range'], value)
        else:
            assert m['range'] is None, f.name
        assert bool(m.get('angle')) == (f.name in ANGLE_FIELDS)
        if f.name in ANGLE_FIELDS:
            assert 'rad' in m['unit'], f'{f.name}: an angle, its unit in rad'


def test_people_docs_convert_angles_to_degrees():
    docs = people_docs()
    assert list(docs) == list(to_people(ControllerSettings()))
    for name, d in docs.items():
        m = ControllerSettings.__dataclass_fields__[d.field_name].metadata
        assert d.doc == m['doc'] and d.description == f'{m["doc"]} [{d.unit}]'
        if d.field_name in ANGLE_FIELDS:
            assert name == d.field_name + '_deg'
            assert d.unit == m['unit'].replace('rad', 'deg')
            assert d.range == pytest.approx(tuple(math.degrees(x) for x in m['range']),
                                            rel=1e-12, abs=1e-9)
        else:
            assert (name, d.unit, d.range) == (d.field_name, m['unit'], m['range'])


def test_every_setting_parameter_is_declared_from_its_field(node):
    docs = people_docs()
    names = [PARAM_OF.get(n, n) for n in docs] + ['setpoint.mode']
    assert set(names) == node._settings_names()
    for pname, d in zip(names, node.describe_parameters(names)):
        doc = docs[SETPOINT_PARAMS.get(pname, pname)]
        assert doc.doc in d.description, pname
        assert f'[{doc.unit}]' in d.description, pname
        if doc.range is None:
            assert not d.floating_point_range, pname
        else:
            r = d.floating_point_range[0]
            assert (r.from_value, r.to_value) == doc.range, pname
            m = ControllerSettings.__dataclass_fields__[doc.field_name].metadata
            scale = math.radians(1.0) if doc.field_name in ANGLE_FIELDS else 1.0
            assert (r.from_value * scale, r.to_value * scale) == pytest.approx(
                m['range'], rel=1e-12), pname


def test_the_ranges_accept_their_ends_and_refuse_beyond(node):
    """The range in force is the metadata's: its ends accepted, a value beyond refused by
    rclpy (the node's values unchanged)."""
    cases = [('amp_flap_deg', 90.0, 90.5), ('amp_flap_deg', 0.1, 0.05),
             ('transition_s', 10.0, 10.5), ('k_theta', -1000.0, -1000.5),
             ('roll_ref_deg', 360.0, 361.0), ('setpoint.climb_rate_m_s', 20.0, 20.5)]
    for name, inside, beyond in cases:
        before = node.get_parameter(name).value
        bad = node.set_parameters([Parameter(name, value=beyond)])[0]
        assert not bad.successful and 'out of range' in bad.reason, (name, bad.reason)
        assert node.get_parameter(name).value == before, name
        good = node.set_parameters([Parameter(name, value=inside)])
        if name.startswith('setpoint.'):
            # Beyond the envelope: refused by the node's own check with its bounds.
            assert not good[0].successful and 'envelope' in good[0].reason
        else:
            assert good[0].successful, (name, good[0].reason)
        node.set_parameters([Parameter(name, value=before)])
