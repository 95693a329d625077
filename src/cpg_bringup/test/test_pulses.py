"""Torque pulses on the main flight (cpg_bringup.studies.pulses)."""
import math

import numpy as np
import pytest

from cpg_bringup.gains.flight_metrics import load_scenario_data
from cpg_bringup.loop_config import config_root
from cpg_bringup.studies.pulses import classify, fly_with_pulse, main

DATA = load_scenario_data(config_root() / 'scenarios' / 'paper_flight.yaml')
I_YY = 0.0012          # Table 1


def test_a_pitch_kick_in_the_climb_is_ridden_out():
    """40 deg/s of pitch rate at 8 s (0.1 s of torque): the flight is knocked (the rates
    differ by more than the kick's half right after it) and back on the undisturbed
    flight within 3 s, its CPG synchronized throughout."""
    ref = fly_with_pulse(DATA, 1, 0.0, 8.0, 0.1, until_s=11.0)
    torque = math.radians(40.0) * I_YY / 0.1
    log = fly_with_pulse(DATA, 1, torque, 8.0, 0.1, until_s=11.0)
    knocked = (log.t > 8.0) & (log.t < 8.5)
    assert np.degrees(np.abs(log.rates_body[knocked, 1] - ref.rates_body[knocked, 1])).max() > 20
    r = classify(log, ref, 'pitch', 40.0, tol_deg=1.0, tol_rate_deg_s=2.0)
    assert r.outcome == 'recovered' and r.t_end_s > 10.99
    assert r.sync_max_deg < 1e-9


def test_cli_rejects_a_zero_pulse_length(capsys):
    with pytest.raises(SystemExit) as e:
        main(['--duration-s', '0'])
    assert e.value.code == 2 and 'duration-s' in capsys.readouterr().err
