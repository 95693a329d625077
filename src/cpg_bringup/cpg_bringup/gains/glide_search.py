"""Grid searches for the glide and the glide-to-flap transition of the paper flight.

1. The glide (sigma = -1, wings at their biases): the body pitch is statically
   unstable (the lift must act ahead of the c.g. against c_m0 = -0.5, about
   23 1/s of divergence), and the actuator is the CPG itself: a bias change reaches
   the joint at the convergence rate lambda, spiralling at the CPG frequency. The
   grid varies lambda, the PD's derivative gain and the lead-lag trim bias, with the
   CPG frequency lowered to 0.5 Hz in the glide, and reports the pitch over 1.5 s.
2. The transition at t_flap: the glide PD faded out over glide_fade_s (beyond the
   paper), the trim biases ramped to the flapping values over bias_ramp_s, lambda
   during the regrowth; reports the flight to 8 s (the body angle of attack range
   after the switch, the altitude).

Run:  python -m cpg_bringup.gains.glide_search [--part glide|transition|both]
"""
from __future__ import annotations

import argparse
import itertools
import math
import warnings

import numpy as np

from .flight_metrics import fly_with_overrides

GLIDE = dict(speed=4.5, aoa_deg=30.0, gamma_deg=-50.0, lam=30.0, f_hz=0.5, amp_ll_deg=45.0,
             kp=1.0, kd=0.1, bias_ll_deg=16.0, bias_pitch_deg=-10.0, theta_ref_deg=-20.0)
TRANSITION = dict(t_flap=1.5, lam_flap=30.0, lam_back_t=3.0, fade_s=1.0, bias_ramp_s=1.5,
                  transition_s=0.5)


def initial_state(speed, aoa_deg, gamma_deg, altitude=30.0):
    a = math.radians(aoa_deg)
    return dict(position_ned_m=[0.0, 0.0, -altitude],
                velocity_body_m_s=[round(speed * math.cos(a), 3), 0.0,
                                   round(speed * math.sin(a), 3)],
                euler_deg=[0.0, gamma_deg + aoa_deg, 0.0])


def glide_scenario(g: dict, duration: float, transition: dict | None = None) -> dict:
    settings = dict(mode='gliding', frequency_min_hz=0.1, convergence_rate=g['lam'],
                    frequency_hz=g['f_hz'], amp_lead_lag_deg=g['amp_ll_deg'],
                    bias_lead_lag_deg=g['bias_ll_deg'], bias_pitch_deg=g['bias_pitch_deg'],
                    glide_kp_lead_lag=g['kp'], glide_kd_lead_lag=g['kd'],
                    glide_theta_ref_deg=g['theta_ref_deg'])
    timeline = []
    if transition is not None:
        tr = transition
        settings.update(glide_fade_s=tr['fade_s'], transition_s=tr['transition_s'])
        timeline = [
            dict(t=tr['t_flap'], label='flap', set=dict(
                mode='flapping', convergence_rate=tr['lam_flap'],
                frequency_hz=1.0 / 0.11, amp_lead_lag_deg=15.0)),
            dict(t=tr['t_flap'], label='biases', ramp_s=tr['bias_ramp_s'],
                 set=dict(bias_lead_lag_deg=-5.0, bias_pitch_deg=0.0)),
            dict(t=max(tr['lam_back_t'], tr['t_flap'] + tr['bias_ramp_s']), label='lambda',
                 set=dict(convergence_rate=10.0))]
    return dict(name='glide', duration_s=duration,
                initial_state=initial_state(g['speed'], g['aoa_deg'], g['gamma_deg']),
                settings=settings, timeline=timeline)


def glide_figures(log, t0=0.5):
    late = log.t >= t0
    pitch = np.degrees(log.euler[:, 1])
    return dict(pitch_max_abs=float(np.max(np.abs(pitch))),
                late_pitch=(float(pitch[late].min()), float(pitch[late].max())),
                late_q_max=float(np.max(np.abs(np.degrees(log.rates_body[late, 1])))),
                speed_end=float(np.linalg.norm(log.velocity_body[-1])),
                lost=bool(np.max(np.abs(np.degrees(log.euler[:, 0]))) > 90.0))


def search_glide(grid: dict, duration=1.5, log=print):
    rows = []
    for values in itertools.product(*grid.values()):
        g = dict(GLIDE, **dict(zip(grid, values)))
        try:
            flight = fly_with_overrides(glide_scenario(g, duration), {}, duration_s=duration)
        except FloatingPointError as error:
            log(f'{dict(zip(grid, values))}: CPG refused ({str(error)[:40]})')
            continue
        f = glide_figures(flight)
        rows.append((g, f))
        log(f'{dict(zip(grid, values))}: max |pitch| {f["pitch_max_abs"]:.0f} deg, pitch after '
            f'0.5 s {f["late_pitch"][0]:.0f}..{f["late_pitch"][1]:.0f} deg, max |q| '
            f'{f["late_q_max"]:.0f} deg/s, V {f["speed_end"]:.1f}' + (' LOST' if f['lost'] else ''),
            flush=True)
    return rows


def search_transition(grid: dict, duration=8.0, log=print):
    rows = []
    for values in itertools.product(*grid.values()):
        tr = dict(TRANSITION, **dict(zip(grid, values)))
        try:
            flight = fly_with_overrides(glide_scenario(GLIDE, duration, tr), {},
                                        duration_s=duration)
        except FloatingPointError:
            log(f'{dict(zip(grid, values))}: CPG refused')
            continue
        after = flight.t >= tr['t_flap']
        aoa = np.degrees(np.arctan2(flight.velocity_body[:, 2], flight.velocity_body[:, 0]))
        lost = bool(np.max(np.abs(np.degrees(flight.euler[:, 0]))) > 90.0)
        alt = -flight.position_ned[:, 2]
        rows.append((tr, dict(aoa=(aoa[after].min(), aoa[after].max()), lost=lost)))
        log(f'{dict(zip(grid, values))}: body aoa after the switch {aoa[after].min():.0f}..'
            f'{aoa[after].max():.0f} deg, altitude {alt[0]:.1f} -> min {alt.min():.1f} -> '
            f'{alt[-1]:.1f} m' + (' LOST' if lost else ''), flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--part', choices=('glide', 'transition', 'both'), default='both')
    a = ap.parse_args(argv)
    warnings.filterwarnings('ignore', category=RuntimeWarning)
    if a.part in ('glide', 'both'):
        print('glide: lambda x kd x lead-lag trim bias (kp 1, 0.5 Hz, from 4.5 m/s, aoa 30 deg)')
        search_glide(dict(lam=[20.0, 30.0, 50.0, 100.0], kd=[0.05, 0.1, 0.2],
                          bias_ll_deg=[8.0, 12.0, 16.0]))
    if a.part in ('transition', 'both'):
        print('transition at 1.5 s: lambda in the regrowth x glide_fade_s x bias ramp')
        search_transition(dict(lam_flap=[30.0, 50.0], fade_s=[0.8, 1.0, 1.3],
                               bias_ramp_s=[1.2, 1.5, 2.0]))


if __name__ == '__main__':
    main()
