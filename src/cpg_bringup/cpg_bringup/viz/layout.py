"""The Foxglove layout of the project, ``config/foxglove_layout.json``, generated here.

    python -m cpg_bringup.viz.layout [--out config/foxglove_layout.json]

One layout for the live view (``live_view``, ``make run ARGS=--live``) and for a
recording (``runs/<run>/recording/recording_0.mcap`` opened in Foxglove): a 3D panel that
follows ``base_link`` (the URDF from ``/robot_description`` posed by ``/tf``, the trail and
the wing-force arrows of the live view), and plots of the body states (roll, pitch,
heading rate, climb: the user script :mod:`cpg_bringup.viz.body_state` computes them from
``/odom`` inside the app, so a recording needs nothing more), the CPG outputs
(``/cpg_state.position_rad``, by joint) and the controller's commands to the CPG
(``/cpg_parameters`` frequency and sigma, ``/flight_mode``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
from typing import List

import foxglove.layouts as fl

from cpg_bringup.viz import body_state

JOINTS = ('right_flap', 'right_pitch', 'right_lead_lag', 'left_flap', 'left_pitch',
          'left_lead_lag')
BODY = body_state.OUTPUT_TOPIC
#: Every topic the layout reads (the tests check each exists where it should).
ROS_TOPICS = ('/robot_description', '/tf', '/odom', '/cpg_state', '/cpg_parameters',
              '/flight_mode')
LIVE_TOPICS = ('/live_view/trail', '/live_view/wing_forces')


def _plot(title: str, series: List[tuple], y_label: str) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        # receive time for every series: the simulated time live (the view's log time), the
        # wall time of a recording's log, the same clock for every plot either way
        paths=[fl.PlotSeries(value=v, label=label, timestamp_method='receiveTime')
               for v, label in series],
        y_axis_label=y_label, show_legend=True, legend_display='top'))


def build_layout() -> fl.Layout:
    three_d = fl.ThreeDeePanel(title='vehicle', config=fl.ThreeDeeConfig(
        follow_tf='base_link', follow_mode='follow-position',
        camera_state=fl.ThreeDeeCameraState(distance=1.5, phi=60.0, theta_offset=135.0,
                                            perspective=True),
        topics={
            '/robot_description': fl.BaseRendererUrdfTopicSettings(
                visible=True, display_mode='visual', show_axis=False),
            '/live_view/trail': fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            '/live_view/wing_forces': fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        }))
    plots = [
        _plot('attitude', [(f'{BODY}.roll_deg', 'roll [deg]'),
                           (f'{BODY}.pitch_deg', 'pitch [deg]')], 'deg'),
        _plot('heading rate', [(f'{BODY}.heading_rate_deg_s', 'heading rate [deg/s]')],
              'deg/s'),
        _plot('climb', [(f'{BODY}.climb_m_s', 'climb [m/s]'),
                        (f'{BODY}.airspeed_m_s', 'airspeed [m/s]')], 'm/s'),
        _plot('CPG outputs', [(f'/cpg_state.position_rad[{i}]', f'{j} [rad]')
                              for i, j in enumerate(JOINTS)], 'rad'),
        _plot('controller commands', [('/cpg_parameters.frequency_hz', 'frequency [Hz]'),
                                      ('/cpg_parameters.sigma', 'sigma')], ''),
    ]
    mode = fl.StateTransitionsPanel(title='flight mode', config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value='/flight_mode.data', label='mode')]))
    column = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=p, proportion=1.0) for p in plots] + [
        fl.SplitItem(content=mode, proportion=0.4)])
    return fl.Layout(
        content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(content=three_d, proportion=1.2),
            fl.SplitItem(content=column, proportion=1.0)]),
        user_scripts={'body_state': fl.UserScript(name='body state from /odom',
                                                  source_code=body_state.SOURCE)})


def layout_json() -> str:
    """The layout as the committed file holds it (indented, stable key order)."""
    return json.dumps(json.loads(build_layout().to_json()), indent=2, sort_keys=True) + '\n'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', type=pathlib.Path,
                        default=pathlib.Path('config') / 'foxglove_layout.json')
    args = parser.parse_args(argv)
    args.out.write_text(layout_json())
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
