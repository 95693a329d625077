"""A picture of the vehicle from a recording: its URDF posed by the recorded /tf (matplotlib).

    python -m cpg_bringup.viz.render runs/<run>/recording --t 17.0 --out vehicle.png

Reads ``/robot_description`` and ``/tf`` from the recording (the reader of
``docs/recording.md``), draws every blade-element strip of the URDF in the pose of the /tf
message nearest ``t`` (world ENU, metres, centred on the c.g.), the wingtip paths over
the wingbeat before it (from the /tf messages of that span, relative to the c.g.) and the
c.g.'s velocity. Nothing
is recomputed from the simulator: what is drawn is what was recorded.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from typing import Dict, Tuple

import numpy as np

from cpg_bringup.viz.scene import chain_pose, quat_to_matrix
from cpg_flight_sim.robot_model import parse_urdf

__all__ = ['load_tf', 'render']


def load_tf(recording) -> Tuple[str, np.ndarray, list]:
    """(URDF text, stamps [s] (N,), per stamp {child: (parent, t, q)}) from a recording."""
    from mcap_ros2.reader import read_ros2_messages
    from ..recording.reader import mcap_files
    files = mcap_files(pathlib.Path(recording))  # FileNotFoundError saying what to give
    urdf, stamps, frames_ = None, [], []
    for f in files:
        for m in read_ros2_messages(str(f), topics=['/robot_description', '/tf']):
            if m.channel.topic == '/robot_description':
                urdf = m.ros_msg.data
                continue
            ts = m.ros_msg.transforms
            if not ts:
                continue
            st = ts[0].header.stamp
            stamps.append(st.sec + 1e-9 * st.nanosec)
            frames_.append({t.child_frame_id: (
                t.header.frame_id,
                (t.transform.translation.x, t.transform.translation.y,
                 t.transform.translation.z),
                (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                 t.transform.rotation.w)) for t in ts})
    if urdf is None or not stamps:
        raise ValueError(f'{recording}: no /robot_description or no /tf recorded')
    order = np.argsort(stamps)
    return urdf, np.asarray(stamps)[order], [frames_[i] for i in order]


def _box_faces(center, size, p, r):
    """The 6 faces (4 corners each, world) of a box in a link at pose (p, r)."""
    c = np.asarray(center, dtype=float)
    h = 0.5 * np.asarray(size, dtype=float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    pts = (c + corners * h) @ r.T + p
    idx = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [pts[list(i)] for i in idx]


def render(recording, t: float, out, beat_s: float = 0.11) -> Dict:
    """Draw the vehicle at the /tf message nearest t; returns what was drawn."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    urdf, stamps, tfs = load_tf(recording)
    model = parse_urdf(urdf)
    world = tfs[0][model.base_link][0]
    k = int(np.argmin(np.abs(stamps - t)))
    links = tfs[k]
    p_b, _ = chain_pose(links, model.base_link, world)

    fig = plt.figure(figsize=(7.5, 6.0))
    ax = fig.add_subplot(projection='3d')
    colors = {'right': (0.85, 0.2, 0.2, 0.8), 'left': (0.2, 0.45, 0.85, 0.8)}
    n_faces = 0
    for link, visuals in model.visuals.items():
        pose = chain_pose(links, link, world)
        if pose is None:
            continue
        p, r = pose
        color = next((c for side, c in colors.items() if link.startswith(side)),
                     (0.4, 0.4, 0.45, 0.9))
        for shape, xyz, rpy, size in visuals:
            if shape == 'box':
                faces = _box_faces(xyz, size, p - p_b, r)
            else:        # cylinder along the rotated axis: drawn as a square prism
                from scipy.spatial.transform import Rotation
                rv = Rotation.from_euler('ZYX', [rpy[2], rpy[1], rpy[0]]).as_matrix()
                rad, length = size
                faces = _box_faces((0, 0, 0), (2 * rad, 2 * rad, length), p - p_b + r @ xyz,
                                   r @ rv)
            ax.add_collection3d(Poly3DCollection(faces, facecolor=color, edgecolor='0.2',
                                                 linewidths=0.15))
            n_faces += len(faces)
    # wingtip paths over the wingbeat before t, relative to the c.g. at each instant
    # (rotated into the world axes of that instant), and the c.g.'s path
    span = {}
    for side, sign in (('right', -1.0), ('left', 1.0)):
        strips = model.visuals.get(f'{side}_wing_outer') or model.visuals[f'{side}_wing']
        span[side] = (f'{side}_wing_outer' if f'{side}_wing_outer' in model.visuals
                      else f'{side}_wing',
                      max(abs(s[1][1]) + 0.5 * s[3][1] for s in strips) * sign)
    sel = np.where((stamps > stamps[k] - beat_s) & (stamps <= stamps[k]))[0]
    for side, (link, y_tip) in span.items():
        tips = []
        for i in sel:
            base = chain_pose(tfs[i], model.base_link, world)
            pose = chain_pose(tfs[i], link, world)
            if base is None or pose is None:
                continue
            tips.append(pose[0] + pose[1] @ np.array([0.0, y_tip, 0.0]) - base[0])
        if tips:
            tips = np.array(tips)
            ax.plot(tips[:, 0], tips[:, 1], tips[:, 2], color=colors[side][:3], lw=1.2,
                    label=f'{side} wingtip, last {beat_s:g} s')
    # the velocity of the c.g. (from the /tf positions around t), 0.05 m per m/s
    i0, i1 = max(k - 1, 0), min(k + 1, len(stamps) - 1)
    if i1 > i0:
        v = (chain_pose(tfs[i1], model.base_link, world)[0]
             - chain_pose(tfs[i0], model.base_link, world)[0]) / (stamps[i1] - stamps[i0])
        ax.quiver(0, 0, 0, *(0.05 * v), color='0.25', lw=1.2, arrow_length_ratio=0.15,
                  label=f'velocity ({np.linalg.norm(v):.1f} m/s, 0.05 m per m/s)')
    lim = 0.45
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_zlim(-lim, lim)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel('east [m]')
    ax.set_ylabel('north [m]')
    ax.set_zlabel('up [m]')
    # seen from behind the vehicle's course, a little to its left and above
    course = np.degrees(np.arctan2(v[1], v[0])) if i1 > i0 else 90.0
    ax.view_init(elev=25, azim=course + 180.0 - 35.0)
    ax.set_title(f'the vehicle at t = {stamps[k]:.2f} s ({world} frame, ENU, '
                 'centred on the c.g.)', fontsize=10)
    ax.legend(loc='upper left', fontsize=8)
    fig.tight_layout()
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return {'t_s': float(stamps[k]), 'faces': n_faces, 'links': len(model.links),
            'out': str(out)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('recording', type=pathlib.Path, help='a bag folder or .mcap file')
    parser.add_argument('--t', type=float, default=17.0, help='simulated time [s]')
    parser.add_argument('--out', type=pathlib.Path, default=None,
                        help='the PNG to write (default runs/vehicle.png of the workspace)')
    args = parser.parse_args(argv)
    if args.out is None:
        from ..command_line import default_out
        args.out = default_out('vehicle.png')
    try:
        info = render(args.recording, args.t, args.out)
    except (ValueError, OSError) as exc:
        print(f'render: {exc}', file=sys.stderr)
        return 2
    print(f'wrote {info["out"]}: the vehicle at t = {info["t_s"]:.3f} s, {info["links"]} '
          f'links, {info["faces"]} faces')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
