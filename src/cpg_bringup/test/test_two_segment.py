"""Jointed-wing helpers: the down/upstroke split of the wingtip path (Fig. 10 figures)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from cpg_bringup.studies.two_segment import NEAR_LEVEL, near_level_settings, stroke_paths


def test_stroke_paths_split_a_known_figure_eight():
    """A tip that rises 3 cm further inboard than it falls, and 2 cm further aft."""
    t = np.linspace(0.0, 2.0, 2001)
    ph = 2 * math.pi * 10.0 * t
    up = 0.2 * np.sin(ph)
    rising = np.cos(ph) > 0                     # d(up)/dt > 0
    y = np.where(rising, 0.24, 0.27)
    x = np.where(rising, -0.01, 0.01)
    tip = np.zeros((t.size, 2, 3))
    tip[:, 0, 0], tip[:, 0, 1], tip[:, 0, 2] = x + 0.1, y + 0.03, -up - 0.02
    d = stroke_paths(SimpleNamespace(tip_t=t, tip_body=tip), np.array([0.1, 0.03, -0.02]))
    assert d['outward_down_m'] == pytest.approx(0.27, abs=1e-3)
    assert d['outward_up_m'] == pytest.approx(0.24, abs=1e-3)
    assert d['upstroke_inboard_m'] == pytest.approx(0.03, abs=2e-3)
    assert d['x_down_m'] == pytest.approx(0.01, abs=1e-3)
    assert d['x_up_m'] == pytest.approx(-0.01, abs=1e-3)


def test_near_level_settings_carry_the_declared_values():
    s = near_level_settings(10.0)
    assert s.frequency_hz == 10.0
    assert math.degrees(s.amp_flap) == pytest.approx(NEAR_LEVEL['amp_flap_deg'])
    assert math.degrees(s.delta0) == pytest.approx(NEAR_LEVEL['delta0_deg'])
    assert (s.k_q, s.k_theta) == (NEAR_LEVEL['k_q'], NEAR_LEVEL['k_theta'])
