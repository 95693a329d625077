"""Draw docs/figures/frames.png: body axes, stroke plane and a wingbeat's wingtip paths.

    python -m cpg_flight_sim.plot_frames [out.png]

Side view (body x-z, FRD: z down drawn downwards) and front view (body y-z) of both
wingtips over one Table-1 wingbeat (flap 50 deg, pitch 30 deg leading by 90 deg,
lead-lag 15 deg in phase with the flap, bias -5 deg), with the leading edge marked.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from .frames import T_bs, T_bw, T_theta_w
from .kinematics import wingtip_positions_body
from .params import WingParams


def main(argv=None) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    argv = sys.argv[1:] if argv is None else argv
    out = argv[0] if argv else 'docs/figures/frames.png'
    wing = WingParams()
    t = np.linspace(0.0, 1.0, 200)
    w = 2 * math.pi
    phi = math.radians(50) * np.sin(w * t)
    theta = math.radians(30) * np.sin(w * t + math.pi / 2)
    psi = math.radians(15) * np.sin(w * t) + math.radians(-5)
    tips = np.array([wingtip_positions_body(wing, np.array([a, b, c, a, b, c, 0.0, 0.0]))
                     for a, b, c in zip(phi, theta, psi)])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.6))
    # side view: x forward to the right, z down drawn down
    ax1.plot(tips[:, 0, 0], -tips[:, 0, 2], label='right tip, one wingbeat')
    down = np.gradient(phi) < 0
    ax1.plot(tips[down, 0, 0], -tips[down, 0, 2], '.', ms=3, label='downstroke')
    n_s = T_bs(wing.stroke_plane_angle_rad) @ [1.0, 0.0, 0.0]
    z_s = T_bs(wing.stroke_plane_angle_rad) @ [0.0, 0.0, 1.0]
    d = np.array(wing.root_offset_m)
    for v, lab, col in ((n_s, 'x_s (stroke-plane normal)', 'C2'),
                        (z_s, 'z_s (in the stroke plane)', 'C3')):
        ax1.annotate('', xy=(d[0] + 0.15 * v[0], -(d[2] + 0.15 * v[2])), xytext=(d[0], -d[2]),
                     arrowprops=dict(arrowstyle='->', color=col))
        ax1.text(d[0] + 0.16 * v[0], -(d[2] + 0.16 * v[2]), lab, color=col, fontsize=8)
    ax1.annotate('', xy=(0.12, 0), xytext=(0, 0), arrowprops=dict(arrowstyle='->'))
    ax1.text(0.125, 0.0, 'x_b', fontsize=9)
    ax1.annotate('', xy=(0, -0.12), xytext=(0, 0), arrowprops=dict(arrowstyle='->'))
    ax1.text(-0.11, -0.13, 'z_b (down)', fontsize=9)
    # the chord at the two stroke reversals
    for k in (50, 150):
        tb = T_bw(wing.stroke_plane_angle_rad, phi[k], psi[k]) @ T_theta_w(theta[k])
        p0 = tips[k, 0]
        le = tb @ [0.05, 0.0, 0.0]
        ax1.plot([p0[0] - le[0], p0[0] + le[0]], [-(p0[2] - le[2]), -(p0[2] + le[2])], 'k-',
                 lw=2)
        ax1.plot(p0[0] + le[0], -(p0[2] + le[2]), 'ko', ms=4)
    ax1.set_xlabel('body x (forward) [m]')
    ax1.set_ylabel('-body z (up) [m]')
    ax1.set_title(f'side view, Theta_s = {math.degrees(wing.stroke_plane_angle_rad):g} deg '
                  '(chords at the reversals; dot = leading edge)', fontsize=9)
    ax1.axis('equal')
    ax1.legend(fontsize=7, loc='lower left')
    # front view: y right to the right, up drawn up
    ax2.plot(tips[:, 0, 1], -tips[:, 0, 2], label='right tip')
    ax2.plot(tips[:, 1, 1], -tips[:, 1, 2], label='left tip (mirror)')
    for s in (1, -1):
        ax2.plot([0, s * d[1]], [0, -d[2]], 'k-', lw=1)
        ax2.plot(s * d[1], -d[2], 'ks', ms=4)
    ax2.annotate('', xy=(0.12, 0), xytext=(0, 0), arrowprops=dict(arrowstyle='->'))
    ax2.text(0.125, 0.0, 'y_b (right)', fontsize=9)
    ax2.set_xlabel('body y (right) [m]')
    ax2.set_ylabel('-body z (up) [m]')
    ax2.set_title('front view from behind: flap > 0 raises the tip; roots at d', fontsize=9)
    ax2.axis('equal')
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
