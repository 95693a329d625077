"""Appendix A model: analytic limits, the blade-element cross-check, orbit and multipliers."""
import math

import numpy as np
import pytest

from cpg_bringup.orbits import appendix_a as A
from cpg_bringup.orbits.appendix_a import AppendixAParams, period_map, rhs, simulate
from cpg_flight_sim.aero import aero_wrench_numpy, ModelData
from cpg_flight_sim.params import VehicleParams, WingParams


def test_without_air_the_model_is_a_projectile():
    p = AppendixAParams(air_density=0.0)
    V0, gamma0, theta = 6.0, math.radians(20.0), math.radians(5.0)
    t, y = simulate(p, [V0, theta - gamma0, 0.0, theta], 0.5)
    vx, vz = V0 * math.cos(gamma0), V0 * math.sin(gamma0) - 9.81 * t   # upward z
    assert y[:, 0] == pytest.approx(np.hypot(vx, vz), rel=1e-6)
    gamma = theta - y[:, 1]
    assert gamma == pytest.approx(np.arctan2(vz, vx), abs=1e-6)
    assert y[:, 3] == pytest.approx(theta)         # no moment: the attitude holds


def test_symmetric_stroke_with_no_offset_gives_no_moment_from_the_arm_x():
    """With d_x = 0 and no lead-lag (B = 0, psi_0 = 0) the arm r_x vanishes, M = r_z X."""
    p = AppendixAParams(amp_lead_lag=0.0, bias_lead_lag=0.0, d_m=(0.0, 0.03, 0.0),
                        amp_flap=0.0)
    x = np.array([5.0, 0.05, 0.0, 0.05])
    # No flap, no lead-lag, no offset: arms are r (0, 1, 0): no pitching moment at all.
    assert rhs(0.123, x, p)[2] == pytest.approx(0.0, abs=1e-12)


def test_period_map_is_the_flow_over_one_wingbeat():
    p = AppendixAParams(frequency_hz=10.0)
    x0 = np.array([5.0, 0.0, 0.0, 0.0])
    t, y = simulate(p, x0, 0.1 + 1e-9, samples_per_beat=400)
    assert period_map(p)(x0) == pytest.approx(y[-1], rel=1e-5, abs=1e-6)


def _blade_element(vp, V, alpha, q, motion):
    """The full model's X, Z, M_y (cpg_flight_sim, both wings) for the same wing motion."""
    phi, phi_dot, psi, psi_dot, th, th_dot = motion
    F, M = aero_wrench_numpy([V * math.cos(alpha), 0.0, V * math.sin(alpha)], [0.0, q, 0.0],
                             [phi, th, psi] * 2 + [0.0, 0.0],
                             [phi_dot, th_dot, psi_dot] * 2 + [0.0, 0.0],
                             ModelData.from_params(vp))
    return np.array([F[0], F[2], M[1]])


def _wingbeat(p, V, alpha, q, vp, n=40):
    t = np.arange(n) / (n * p.frequency_hz)
    a = np.array([A.forces(V, alpha, q, A.wing_motion(tk, p.delta0, p), p) for tk in t])
    b = np.array([_blade_element(vp, V, alpha, q, A.wing_motion(tk, p.delta0, p)) for tk in t])
    return a, b


def test_one_point_model_is_the_blade_element_model_with_one_element():
    """Where the appendix's assumptions hold exactly (one blade element, whose midpoint
    R/2 is both the flow point and the c.p.), Eq. (26)-(31) with the exact flow and the
    vehicle terms (Theta_s = 20 deg, c_m0, rotational lift, pitch rate) give the full
    model's forces and moment to rounding, along a whole wingbeat. This pins the signs
    of Eq. (27)-(29) (the erratum) and of M = r_z X - r_x Z."""
    vp = VehicleParams(wing=WingParams(n_elements=1))
    p = AppendixAParams(r_cp_m=0.16, r_alpha_m=0.16, frequency_hz=8.0,
                        delta0=math.radians(-80.0), small_angle=False,
                        stroke_plane_angle_rad=vp.wing.stroke_plane_angle_rad,
                        c_m0=vp.aero.c_m0, rotational_lift=True, body_rate_in_flow=True)
    a, b = _wingbeat(p, 6.0, 0.1, 2.5, vp)
    assert np.all(np.max(np.abs(b), axis=0) > [1.0, 5.0, 0.1])    # a real load
    assert a == pytest.approx(b, abs=1e-12)


def test_small_angle_flow_of_eq_27_agrees_for_small_strokes():
    """Eq. (27) drops cos(phi), cos(psi) and the V sin(psi) sin(phi) term of the flow:
    at 10 deg of flap and 3 deg of lead-lag that costs below 5 % (rms over a beat) in
    X, Z and M against the one-element blade model."""
    vp = VehicleParams(wing=WingParams(n_elements=1, stroke_plane_angle_rad=0.0))
    p = AppendixAParams(r_cp_m=0.16, r_alpha_m=0.16, frequency_hz=8.0, c_m0=vp.aero.c_m0,
                        delta0=math.radians(-80.0), amp_flap=math.radians(10.0),
                        amp_lead_lag=math.radians(3.0), bias_lead_lag=0.0,
                        rotational_lift=True)
    a, b = _wingbeat(p, 6.0, 0.1, 0.0, vp)
    rel = np.sqrt(np.mean((a - b) ** 2, axis=0) / np.mean(b ** 2, axis=0))
    assert np.all(rel < 0.05), rel


def test_twenty_element_wing_against_the_two_point_model():
    """The full vehicle (20 elements) against the model with the flow at R/sqrt(3) and the
    arm at the c.p. 0.64 R (the defaults), body held at 6 m/s, alpha 8 deg: the lift, the
    wingbeat mean of Z, is within 5 % and the pitching moment's trace within 30 % rms
    (what one point can do for a load that grows with r^2; docs/stability.md)."""
    vp = VehicleParams()
    p = AppendixAParams.from_vehicle(vp, _Settings(), 7.45, extended=True,
                                     delta0=math.radians(-79.0))
    a, b = _wingbeat(p, 6.09, math.radians(8.05), 0.0, vp, n=60)
    assert a[:, 1].mean() == pytest.approx(b[:, 1].mean(), rel=0.05)
    rel = np.sqrt(np.mean((a - b) ** 2, axis=0) / np.mean(b ** 2, axis=0))
    assert rel[1] < 0.10 and rel[2] < 0.30, rel


class _Settings:
    """The controller settings from_vehicle reads (config/flight_controller.yaml gains)."""

    amp_flap, amp_pitch, amp_lead_lag = (math.radians(v) for v in (50.0, 30.0, 15.0))
    bias_flap, bias_pitch, bias_lead_lag = 0.0, 0.0, math.radians(-5.0)
    delta_nominal, delta0 = math.radians(90.0), math.radians(-195.0)
    k_theta, k_q, delta32_limit = -3.0, -0.1, math.radians(90.0)
    theta_ref = 0.0


@pytest.fixture(scope='module')
def trim_5():
    """The vehicle-terms model trimmed at 5 m/s level flight (f and Delta solved for),
    from the full model's 5 m/s trim (f 7.34 Hz, Delta -77.8 deg, flap phase 82 deg at
    its section, where (V, alpha, q, theta) = (5.14, 0.238, -3.27, 0.152))."""
    p = AppendixAParams.from_vehicle(VehicleParams(), _Settings(), 7.34, extended=True,
                                     delta0=math.radians(-77.8), exo_phase=math.radians(82.2))
    return A.matched_orbit(p, np.array([5.14, 0.238, -3.27, 0.152]), speed_m_s=5.0)


def test_matched_orbit_is_periodic_and_level(trim_5):
    o = trim_5
    assert o.converged, o.message
    P = period_map(o.params, rtol=1e-11, atol=1e-13)
    assert np.max(np.abs(P(o.x) - o.x)) < 1e-8
    assert o.means['speed_m_s'] == pytest.approx(5.0, abs=1e-8)
    assert o.means['climb_m_s'] == pytest.approx(0.0, abs=1e-8)


def test_multipliers_product_is_liouvilles_integral_of_the_trace(trim_5):
    """det(monodromy) = exp(integral of tr(df/dx) over the beat): finite differences of
    the period map against a quadrature of the right-hand side's own Jacobian."""
    o = trim_5
    assert abs(np.prod(o.multipliers)) == pytest.approx(o.liouville, rel=1e-5)
    assert o.liouville < 1.0                 # the flow contracts volume


def test_a_perturbation_grows_or_decays_at_the_dominant_multiplier(trim_5):
    """Along the dominant (real) eigenvector, 1e-4 of perturbation changes by |mu|max per
    beat in the nonlinear model (8 beats, within 1 %), as the multiplier says."""
    o = trim_5
    mu, vec = A.multipliers(o.params, o.x)
    assert abs(mu[0].imag) < 1e-9
    d0 = np.real(vec[:, 0])
    d0 *= 1e-4 / np.linalg.norm(d0)
    P = period_map(o.params, rtol=1e-11, atol=1e-13)
    x = o.x + d0
    for _ in range(8):
        x = P(x)
    rate = (np.linalg.norm(x - o.x) / 1e-4) ** (1.0 / 8)
    assert rate == pytest.approx(abs(mu[0]), rel=0.01)


def test_exo_phase_of_cpg_maps_the_hopf_state_to_the_flap_sine():
    for s in np.linspace(-3.0, 3.0, 7):
        rho = 0.87
        ph = A.exo_phase_of_cpg([rho * math.cos(s), rho * math.sin(s)])
        assert rho * math.sin(ph) == pytest.approx(rho * math.cos(s), abs=1e-12)
        # and moving the same way: the Hopf state turns with ds/dt = +omega, so the flap's
        # rate -rho omega sin(s) must be A omega cos(ph) (a mirrored phase fails here)
        assert math.cos(ph) == pytest.approx(-math.sin(s), abs=1e-12)
