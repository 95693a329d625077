"""The conventions every command follows (cpg_bringup.command_line) and the main job's
summary windows, without starting a node."""
import pathlib

from cpg_controller.scenario import load_scenario, scenario_from_mapping
import pytest

from cpg_bringup import command_line
from cpg_bringup.analysis import cli
from cpg_bringup.run_summary import reached_windows, scenario_windows
from cpg_bringup.run_summary import window_table

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'


def test_a_scenario_is_taken_by_name_or_by_file(tmp_path):
    by_name = command_line.scenario_path('paper_flight', CONFIG)
    assert by_name == CONFIG / 'scenarios' / 'paper_flight.yaml'
    assert command_line.scenario_path('paper_flight.yaml', CONFIG) == by_name
    own = tmp_path / 'mine.yaml'
    own.write_text('name: mine\nduration_s: 1\n')
    assert command_line.scenario_path(own, CONFIG) == own
    with pytest.raises(command_line.UnknownScenario) as error:
        command_line.scenario_path('paper_flihgt', CONFIG)
    message = str(error.value)
    assert '\n' not in message and 'paper_flight_eq19' in message   # lists the names


def test_the_exported_ros_domain_is_honoured(monkeypatch):
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    assert command_line.ros_domain_id(None, fallback=77) == 77
    monkeypatch.setenv('ROS_DOMAIN_ID', '161')
    assert command_line.ros_domain_id(None, fallback=77) == 161
    assert command_line.ros_domain_id(5, fallback=77) == 5          # --domain-id wins
    monkeypatch.setenv('ROS_DOMAIN_ID', 'abc')
    with pytest.raises(ValueError, match='ROS_DOMAIN_ID=abc'):
        command_line.ros_domain_id(None, fallback=77)
    with pytest.raises(ValueError, match='--domain-id 300'):
        command_line.ros_domain_id(300, fallback=77)


def test_outputs_default_under_runs(monkeypatch, tmp_path):
    monkeypatch.setenv('CPG_FLIGHT_ROOT', str(tmp_path))
    assert command_line.default_out('analysis', 'sweep_bias') == \
        tmp_path / 'runs' / 'analysis' / 'sweep_bias'
    args = cli.build_parser().parse_args(['sweep-bias'])
    assert args.out == tmp_path / 'runs' / 'analysis' / 'sweep_bias'


def test_summary_windows_come_from_the_scenario():
    paper = scenario_windows(load_scenario(CONFIG / 'scenarios' / 'paper_flight.yaml'), CONFIG)
    assert paper['turn_steady'] == (15.0, 20.0) and paper['final_2s'] == (28.0, 30.0)
    # A scenario not listed in summary_windows.yaml: one window per labelled phase.
    straight = scenario_from_mapping({
        'name': 'unlisted', 'duration_s': 12.0, 'timeline': [
            {'t': 2.0, 'label': 'per-beat feedback', 'set': {'beat_feedback': True}},
            {'t': 2.0, 'set': {'k_theta': -2.0}},
            {'t': 8.0, 'label': 'push', 'ramp_s': 1.0, 'set': {'delta0_deg': -147.0}}]})
    windows = scenario_windows(straight, CONFIG)
    assert windows == {'start': (0.0, 2.0), 'per-beat feedback': (2.0, 8.0),
                       'push': (8.0, 12.0), 'final_2s': (10.0, 12.0)}
    assert 'turn_steady' not in windows
    kept, missing = reached_windows(windows, 5.0)
    assert kept == {'start': (0.0, 2.0), 'per-beat feedback': (2.0, 5.0)}
    assert missing == ['push', 'final_2s']


def test_the_window_table_says_what_is_missing():
    flight = {'ascent': {'window_s': [0.0, 10.0], 'mean_roll_deg': 0.01,
                         'mean_yaw_rate_deg_s': -0.2, 'altitude_gain_m': 7.5},
              'ground': {'contact': False}}
    lines = window_table(flight)
    assert len(lines) == 3 and 'ascent' in lines[2] and '+7.50' in lines[2]
    assert lines[2].endswith('no cpg_state') and 'nan' not in ' '.join(lines)


def test_analysis_without_a_bag_is_one_line(tmp_path, capsys):
    (tmp_path / 'run' / 'recording').mkdir(parents=True)
    with pytest.raises(SystemExit) as error:
        cli.main(['figures', '--recording', str(tmp_path / 'run'), '--out', str(tmp_path)])
    message = str(error.value.code)
    assert '\n' not in message and str(tmp_path / 'run' / 'recording') in message
    with pytest.raises(SystemExit) as error:
        cli.main(['figures', '--scenario', 'no_such_flight', '--out', str(tmp_path)])
    assert 'paper_flight' in str(error.value.code)
