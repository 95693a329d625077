"""Floquet multipliers of periodic flapping flight: across trim speeds or a gain, with a check.

    python -m cpg_bringup.studies.floquet_cli [--trim runs/trim/trim.json | --speeds 5 6 7]
    python -m cpg_bringup.studies.floquet_cli --gain k_theta --values -2 -3 -4 [--speed 6]

For each operating point the periodic orbit is found by shooting (the period an
unknown, `cpg_bringup.orbits.trim.shoot`), the monodromy matrix of the one-wingbeat map
by central differences, and its eigenvalues, the Floquet multipliers. The trivial
multiplier (a shift along the orbit) is, among the multipliers within 0.02 of 1,
the one whose eigenvector lies closest to the flow; it is dropped from |mu|max.

The check: perturb the orbit along the dominant (non-trivial) eigenvector
(its real part), fly N beats with the nonlinear map, and measure the decay per
beat, rate = (|dz_N| / |dz_0|)^(1/N); it must agree with |mu|max within 10 %.
The rate in the mode's own coordinates (V^-1 dz, exact for a complex pair) is
printed too.

The Appendix A model (orbits/appendix_a.py), with the full vehicle's mass, I_yy,
wing, root offset and c.p., the same gains and lead-lag phase Delta = Delta_21 +
Delta_0 - K theta - K_q q, in two variants ('vehicle': with the stroke-plane angle,
c_m0, rotational lift, pitch damping and exact flow of the full model; 'printed':
the appendix as printed, sign erratum fixed). For each, its orbit at the same f and
Delta_0, and its orbit at the full orbit's mean speed and climb (f and Delta_0
solved for); its four multipliers are printed next to the full model's longitudinal
ones, with their product against Liouville's integral of the Jacobian's trace.

Without --trim/--speeds/--gain the operating point is config/flight_controller.yaml
as it stands (frequency and Delta_0 included).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import sys
import time

import numpy as np
from cpg_controller.controller import ControllerSettings

from ..orbits.trim import TrimBeatMap, default_settings, shoot, trim_settings, trim_table
from ..orbits import appendix_a
from ..orbits.appendix_a import AppendixAParams
from ..orbits.floquet import floquet
from ..orbits.loop_map import describe_multiplier

TOLERANCE = 0.10


def flow_direction(P_of_period, z: np.ndarray, period: float, dt: float = 1e-4) -> np.ndarray:
    """d z / d t along the orbit at z: (P_{T+dt}(z) - P_T(z)) / dt."""
    return (P_of_period(period + dt)(z) - P_of_period(period)(z)) / dt


def analyse_orbit(settings: ControllerSettings, z: np.ndarray, period: float,
                  check_beats: int = 10, size: float = 1e-3) -> dict:
    """Multipliers at the orbit (z, period) and the perturbation check."""
    def P_of(T):
        return TrimBeatMap(settings, period_s=T)
    P = P_of(period)
    eps = P.default_eps()
    fl = floquet(P, z, eps)
    mu, V = fl.multipliers, fl.vectors
    flow = flow_direction(P_of, z, period)
    cosines = np.abs(np.conj(V).T @ flow) / (np.linalg.norm(V, axis=0) * np.linalg.norm(flow))
    # The trivial multiplier: among those within 0.02 of 1, the one along the flow
    # (a physical mode can also sit near 1); none there: the one closest to 1.
    near = [k for k in range(mu.size) if abs(mu[k] - 1.0) < 0.02]
    trivial = (max(near, key=lambda k: cosines[k]) if near
               else int(np.argmin(np.abs(mu - 1.0))))
    rest = [k for k in range(mu.size) if k != trivial]
    dom = rest[0]
    kinds = [describe_multiplier(V[:, k]) for k in range(mu.size)]
    # Perturbation check with the nonlinear map.
    d0 = np.real(V[:, dom])
    if np.linalg.norm(d0) < 1e-12:
        d0 = np.imag(V[:, dom])
    d0 = d0 / np.linalg.norm(d0) * size
    Vinv = np.linalg.inv(V)
    x = z + d0
    norms, modal = [np.linalg.norm(d0)], [abs((Vinv @ d0)[dom])]
    for _ in range(check_beats):
        x = P(x)
        if not np.all(np.isfinite(x)):
            break
        d = x - z
        norms.append(float(np.linalg.norm(d)))
        modal.append(float(abs((Vinv @ d)[dom])))
    n = len(norms) - 1
    rate = (norms[-1] / norms[0]) ** (1.0 / n) if n > 0 else math.nan
    rate_modal = (modal[-1] / modal[0]) ** (1.0 / n) if n > 0 else math.nan
    mu_max = float(abs(mu[dom]))
    return dict(
        multipliers=[[float(m.real), float(m.imag)] for m in mu],
        kinds=kinds, trivial_index=trivial, trivial=[float(mu[trivial].real),
                                                     float(mu[trivial].imag)],
        mu_max=mu_max, dominant=[float(mu[dom].real), float(mu[dom].imag)],
        dominant_kind=kinds[dom],
        check_beats=n, check_norms=norms, check_rate=float(rate),
        check_rate_modal=float(rate_modal),
        check_rel_error=float(abs(rate - mu_max) / mu_max),
        check_ok=bool(abs(rate - mu_max) <= TOLERANCE * mu_max))


def longitudinal(result: dict, count: int = 4) -> list:
    """The largest non-trivial multipliers whose eigenvectors are mostly longitudinal."""
    out = []
    for k, (m, kind) in enumerate(zip(result['multipliers'], result['kinds'])):
        if k != result['trivial_index'] and kind == 'longitudinal':
            out.append(complex(*m))
    return out[:count]


def appendix_a_multipliers(settings: ControllerSettings, period_s: float, z: np.ndarray,
                           means: dict, vehicle=None, previous: dict | None = None) -> dict:
    """The Appendix A model's orbits next to the full model's orbit z (period_s, means).

    Two variants (orbits/appendix_a.py, docs/stability.md): 'vehicle', with the full
    vehicle's stroke-plane angle, c_m0, rotational lift, pitch damping and exact flow,
    and 'printed', the appendix as printed (sign erratum fixed). Both take the full
    model's mass, I_yy, wing, root offset, c.p., amplitudes, biases and gains, the
    frequency 1/T' of its orbit and its flap phase at the section. For each:
    'same', the orbit at the same f and Delta_0 (Newton from the full model's
    (V, alpha, q, theta)), and 'matched', the orbit with the full orbit's mean
    horizontal speed and climb, f and Delta_0 solved for (from the full orbit, else
    from `previous`, the last operating point's result: continuation)."""
    from cpg_flight_sim.params import load_vehicle_config
    vehicle = vehicle if vehicle is not None else load_vehicle_config().vehicle
    u, w = z[0], z[2]
    x0 = np.array([math.hypot(u, w), math.atan2(w, u), z[6], z[4]])
    out = dict(start=x0.tolist())
    for name, extended in (('vehicle', True), ('printed', False)):
        p = AppendixAParams.from_vehicle(vehicle, settings, 1.0 / period_s, extended=extended,
                                         exo_phase=appendix_a.exo_phase_of_cpg(z[8:10]))
        same = appendix_a.find_orbit(p, x0)
        matched = appendix_a.matched_orbit(p, x0, means['speed_m_s'], means['climb_m_s'])
        prev = (previous or {}).get(name, {}).get('matched', {})
        if not matched.converged and prev.get('converged'):
            q = p.replace(frequency_hz=prev['frequency_hz'],
                          delta0=math.radians(prev['delta_deg']))
            matched = appendix_a.matched_orbit(q, np.asarray(prev['x']), means['speed_m_s'],
                                               means['climb_m_s'])
            matched = dataclasses.replace(matched, message=matched.message + ' (continued '
                                          'from the previous operating point)')
        out[name] = dict(same=same.as_dict(), matched=matched.as_dict())
    return out


def _appendix_lines(a: dict, full_means: dict, delta_full_deg: float) -> list:
    lines = []
    for name, title in (('vehicle', 'Appendix A, vehicle terms'), ('printed',
                                                                   'Appendix A, as printed')):
        for key, what in (('same', 'same f, Delta'), ('matched', 'matched V, climb')):
            o = a[name][key]
            head = f'  {title} ({what}): '
            if not o['converged']:
                lines.append(head + f'no orbit ({o["message"]})')
                continue
            m = o['means']
            mus = '; '.join(_fmt(mu) for mu in o['multipliers'])
            lines.append(head + f'f {o["frequency_hz"]:.4f} Hz, Delta {o["delta_deg"]:.2f} deg '
                         f'(full {delta_full_deg:.2f}), V {m["speed_m_s"]:.3f} m/s, climb '
                         f'{m["climb_m_s"]:+.3f} m/s, pitch {math.degrees(m["pitch_rad"]):.2f} '
                         f'deg (full {math.degrees(full_means["pitch_rad"]):.2f}): {mus}; '
                         f'product {o["product"]:.5f} vs Liouville {o["liouville"]:.5f}')
    return lines


def _fmt(m) -> str:
    m = complex(*m) if not isinstance(m, complex) else m
    return f'{m.real:+.4f}{m.imag:+.4f}j (|{abs(m):.4f}|)'


def operating_points(args, base: ControllerSettings, log):
    """[(label, x_value, settings, z0 or None, period or None)]."""
    pts = []
    if args.gain:
        if args.gain not in ControllerSettings.field_names():
            raise SystemExit(f'--gain {args.gain}: not a ControllerSettings field')
        ref = base
        z0, T0 = None, None
        if args.speed is not None:
            t = trim_table([args.speed], base, with_floquet=False, log=log)[0]
            if not t.converged:
                raise SystemExit(f'no trim at {args.speed} m/s: {t.message}')
            ref = trim_settings(base, t.frequency_hz, t.delta0_deg)
            z0, T0 = np.asarray(t.z), t.period_s
        for v in args.values:
            pts.append((f'{args.gain} = {v:g}', v, ref.replace(**{args.gain: float(v)}), z0, T0))
        return pts, args.gain
    trims = None
    if args.trim:
        trims = json.loads(pathlib.Path(args.trim).read_text())['points']
    elif args.speeds:
        trims = [t.as_dict() for t in trim_table(args.speeds, base, with_floquet=False,
                                                 log=log)]
    if trims is None:
        s = trim_settings(base, base.frequency_hz, math.degrees(base.delta0))
        return [('config', math.nan, s, None, None)], 'config'
    for t in trims:
        if not t['converged']:
            log(f'V {t["speed_m_s"]:.2f}: trim not converged ({t["message"]}); skipped')
            continue
        pts.append((f'V = {t["speed_m_s"]:g} m/s', t['speed_m_s'],
                    trim_settings(base, t['frequency_hz'], t['delta0_deg']),
                    np.asarray(t['z']), t['period_s']))
    return pts, 'speed'


def orbit_for(settings, z0, T0, log, settle: int = 60):
    """Shoot the orbit; from the trim's orbit when known, else after settling."""
    P = TrimBeatMap(settings)
    if z0 is None:
        z = P.settle(P.initial_guess(5.0), beats=settle)
        if not np.all(np.isfinite(z)):
            return None
    else:
        z = z0
    o = shoot(settings, z, T0)
    return o


def _appendix_matched(r: dict):
    """The vehicle-terms Appendix A orbit at matched speed and climb, if one was found."""
    a = ((r.get('appendix_a') or {}).get('vehicle') or {}).get('matched') or {}
    return a if a.get('converged') else None


def plot(results, xname, path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    ok = [r for r in results if 'floquet' in r]
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.4), constrained_layout=True)
    th = np.linspace(0, 2 * np.pi, 400)
    ax[0].plot(np.cos(th), np.sin(th), 'k-', lw=0.8)
    cmap = plt.get_cmap('viridis')
    for i, r in enumerate(ok):
        c = cmap(i / max(len(ok) - 1, 1))
        mu = np.array([complex(*m) for m in r['floquet']['multipliers']])
        k = r['floquet']['trivial_index']
        keep = np.ones(mu.size, bool)
        keep[k] = False
        ax[0].plot(mu[keep].real, mu[keep].imag, 'o', color=c, ms=5, label=r['label'])
        ax[0].plot(mu[k].real, mu[k].imag, 'x', color=c, ms=7)
        a = _appendix_matched(r)
        if a is not None:
            ma = np.array([complex(*m) for m in a['multipliers']])
            ax[0].plot(ma.real, ma.imag, 's', mfc='none', color=c, ms=7)
    ax[0].plot([], [], 'kx', label='trivial (phase)')
    ax[0].plot([], [], 'ks', mfc='none', label='Appendix A model (vehicle terms, matched)')
    ax[0].set_aspect('equal')
    ax[0].set_xlabel(r'Re $\mu$')
    ax[0].set_ylabel(r'Im $\mu$')
    ax[0].set_title('Floquet multipliers (unit circle)')
    ax[0].grid(True, alpha=0.3)
    ax[0].legend(fontsize=7, loc='lower left')
    # |mu| vs the parameter.
    xs = [r['x'] for r in ok] if xname != 'config' else list(range(len(ok)))
    top = 4
    for j in range(top):
        ys = []
        for r in ok:
            mu = [abs(complex(*m)) for k, m in enumerate(r['floquet']['multipliers'])
                  if k != r['floquet']['trivial_index']]
            ys.append(mu[j] if j < len(mu) else np.nan)
        ax[1].plot(xs, ys, 'o-', label=f'{j + 1}. largest |mu|')
    ax[1].plot(xs, [r['floquet']['check_rate'] for r in ok], 'k^', mfc='none', ms=9,
               label='check: measured rate per beat')
    # The Appendix A model's (vehicle terms, matched speed and climb) two largest |mu|.
    for j, mark in enumerate(('ks--', 'kD:')):
        ya = []
        for r in ok:
            a = _appendix_matched(r)
            mu = sorted((abs(complex(*m)) for m in a['multipliers']), reverse=True) if a else []
            ya.append(mu[j] if j < len(mu) else np.nan)
        if np.any(np.isfinite(ya)):
            ax[1].plot(xs, ya, mark, mfc='none', ms=6, lw=0.8,
                       label=f'Appendix A model: {j + 1}. largest |mu|')
    ax[1].axhline(1.0, color='r', lw=0.8, ls='--')
    ax[1].set_xlabel({'speed': 'trim speed V [m/s]', 'config': 'operating point'}.get(
        xname, xname))
    ax[1].set_ylabel(r'$|\mu|$ (trivial dropped)')
    ax[1].set_title(r'$|\mu|$ vs ' + ('speed' if xname == 'speed' else xname))
    ax[1].grid(True, alpha=0.3)
    ax[1].legend(fontsize=7)
    for i, r in enumerate(ok):
        c = cmap(i / max(len(ok) - 1, 1))
        f = r['floquet']
        n = np.arange(len(f['check_norms']))
        ax[2].semilogy(n, np.array(f['check_norms']) / f['check_norms'][0], 'o', color=c,
                       ms=4, label=f"{r['label']}: rate {f['check_rate']:.4f}")
        ax[2].semilogy(n, f['mu_max'] ** n, '-', color=c, lw=1)
    ax[2].set_xlabel('wingbeats after the perturbation')
    ax[2].set_ylabel(r'$|\delta z_n| / |\delta z_0|$')
    ax[2].set_title(r'check: dots nonlinear flight, lines $|\mu|_{max}^n$')
    ax[2].grid(True, alpha=0.3, which='both')
    ax[2].legend(fontsize=7)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--trim', help='trim.json from cpg_bringup.orbits.trim (its orbits are used)')
    ap.add_argument('--speeds', type=float, nargs='+', help='trim these speeds first [m/s]')
    ap.add_argument('--gain', help='a ControllerSettings field to vary (SI units, rad)')
    ap.add_argument('--values', type=float, nargs='+', help='values of --gain')
    ap.add_argument('--speed', type=float, default=None,
                    help='with --gain: at the trim for this speed (default: the config)')
    ap.add_argument('--beats', type=int, default=10, help='wingbeats of the check')
    ap.add_argument('--size', type=float, default=1e-3,
                    help='size of the check perturbation (2-norm of dz)')
    ap.add_argument('--config', default=None, help='flight_controller.yaml (default config/)')
    ap.add_argument('--out', default=None,
                    help='output directory (default runs/floquet of the workspace)')
    ap.add_argument('--no-appendix-a', action='store_true')
    args = ap.parse_args(argv)
    if args.gain and not args.values:
        ap.error('--gain needs --values')
    base = default_settings(args.config)
    from ..command_line import default_out
    out = pathlib.Path(args.out) if args.out else default_out('floquet')
    out.mkdir(parents=True, exist_ok=True)

    def log(m):
        print(m, flush=True)
    t0 = time.monotonic()
    points, xname = operating_points(args, base, log)
    results = []
    n_fail = 0
    previous = None
    for label, xv, settings, z0, T0 in points:
        ts = time.monotonic()
        r = dict(label=label, x=xv, frequency_hz=settings.frequency_hz,
                 delta0_deg=math.degrees(settings.delta0))
        o = orbit_for(settings, z0, T0, log)
        if o is None or not o.converged:
            r['message'] = 'no periodic orbit: ' + (o.message if o else 'settling run lost')
            log(f'{label}: {r["message"]}')
            results.append(r)
            n_fail += 1
            continue
        f = analyse_orbit(settings, o.z, o.period_s, check_beats=args.beats, size=args.size)
        r.update(period_s=o.period_s, z=o.z.tolist(), means=o.means, floquet=f)
        if not args.no_appendix_a:
            r['appendix_a'] = appendix_a_multipliers(settings, o.period_s, o.z, o.means,
                                                     previous=previous)
            previous = r['appendix_a']
        results.append(r)
        n_fail += not f['check_ok']
        lines = [f'{label}: f {settings.frequency_hz:.4f} Hz, Delta_0 '
                 f'{math.degrees(settings.delta0):.3f} deg, orbit {o.means["speed_m_s"]:.3f} m/s '
                 f'climb {o.means["climb_m_s"]:+.3f} m/s pitch '
                 f'{math.degrees(o.means["pitch_rad"]):.2f} deg (residual {o.residual:.1e}, '
                 f'{time.monotonic() - ts:.1f} s)',
                 f'  trivial multiplier {_fmt(f["trivial"])}']
        shown = [(m, k) for j, (m, k) in enumerate(zip(f['multipliers'], f['kinds']))
                 if j != f['trivial_index']][:6]
        lines.append('  largest non-trivial: ' + '; '.join(f'{_fmt(m)} {k}' for m, k in shown))
        lines.append(f'  check: perturbed along the dominant ({f["dominant_kind"]}) mode, '
                     f'{f["check_beats"]} beats: rate {f["check_rate"]:.4f} per beat (modal '
                     f'{f["check_rate_modal"]:.4f}) vs |mu|max {f["mu_max"]:.4f}: '
                     f'{100 * f["check_rel_error"]:.2f} % -> '
                     f'{"agree" if f["check_ok"] else "DISAGREE"} (within 10 %)')
        lon = longitudinal(f)
        lines.append('  full model, longitudinal: ' + '; '.join(_fmt(m) for m in lon))
        if r.get('appendix_a') is not None:
            lines += _appendix_lines(r['appendix_a'], o.means,
                                     math.degrees(settings.delta_nominal + settings.delta0))
        log('\n'.join(lines))
    (out / 'floquet.json').write_text(json.dumps(
        dict(x_name=xname, results=results, wall_s=time.monotonic() - t0), indent=1,
        default=float))
    plot(results, xname, out / 'floquet.png')
    log(f'wrote {out / "floquet.json"} and {out / "floquet.png"} '
        f'({time.monotonic() - t0:.1f} s); {n_fail} failure(s)')
    return 0 if n_fail == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
