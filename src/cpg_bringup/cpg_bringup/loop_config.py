"""The closed loop in one process, built from a config directory and a scenario: the one
place that finds `config/` and reads its files the way the nodes read them.

    cfg = config_root()                                   # installed share, else the source tree
    loop = build_loop(load_scenario('paper_flight', cfg), cfg)
    log, wall_s = fly_in_process(load_scenario('paper_flight', cfg), cfg)

What a flight is built from, each from the file its node starts with:
`flight_controller.yaml` (ControllerSettings), `cpg_network.yaml` (the CPG network and its
seed), `vehicle.yaml` (the vehicle), `flight_sim.yaml` (the wind and sensor models). The
main job, trim, stability, gain design, the studies, the Gymnasium environment and the
tests all build their loops here, so a flight in one process is the nodes' flight.
"""
from __future__ import annotations

import os
import pathlib
import time

import numpy as np
import yaml

from . import command_line
from .command_line import JobError

#: the files a flight reads from a config directory
CONFIG_FILES = ('flight_controller.yaml', 'cpg_network.yaml', 'vehicle.yaml',
                'flight_sim.yaml')


def _is_config_dir(path: pathlib.Path) -> bool:
    return (path / 'flight_controller.yaml').is_file() and (path / 'vehicle.yaml').is_file()


def config_root(explicit=None) -> pathlib.Path:
    """The config directory: `explicit` if given; else the installed share of cpg_bringup
    (`share/cpg_bringup/config`, what `make build` installs: with colcon's
    --symlink-install its files are links to the source tree's); else the source tree's
    (`$CPG_FLIGHT_ROOT/config`, then the first parent of this file holding one); else
    `./config`."""
    if explicit is not None:
        return pathlib.Path(explicit)
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(pathlib.Path(get_package_share_directory('cpg_bringup')) / 'config')
    except Exception:       # noqa: BLE001 - not installed, or no ament index
        pass
    root = os.environ.get('CPG_FLIGHT_ROOT')
    if root:
        candidates.append(pathlib.Path(root) / 'config')
    candidates += [parent / 'config' for parent in pathlib.Path(__file__).resolve().parents]
    for c in candidates:
        if _is_config_dir(c):
            return c
    return pathlib.Path.cwd() / 'config'


def config_file(config_dir, name: str) -> pathlib.Path:
    """`config_dir/name`, or a one-line JobError saying how to get it back."""
    path = pathlib.Path(config_dir) / name
    if not path.is_file():
        raise JobError(f'config file {path} is missing; restore it from git or pass '
                       f'--config-dir with a folder that has {name}')
    return path


def scenario_path(name_or_path, config_dir=None) -> pathlib.Path:
    """A scenario's YAML file from its name (in `<config>/scenarios/`) or its path."""
    try:
        return command_line.scenario_path(name_or_path, config_root(config_dir))
    except command_line.UnknownScenario as error:
        raise JobError(str(error)) from None


def load_scenario(name_or_path, config_dir=None):
    """The Scenario of a name or a path (one-line JobError if it cannot be read)."""
    from cpg_controller.scenario import load_scenario as load
    path = scenario_path(name_or_path, config_dir)
    try:
        return load(path)
    except (OSError, ValueError, yaml.YAMLError) as error:
        raise JobError(f'{path}: {" ".join(str(error).split())}') from None


def node_parameters(path, node: str) -> dict:
    """The `ros__parameters` of `node` in a ROS 2 parameter file ({} if none)."""
    data = yaml.safe_load(pathlib.Path(path).read_text()) or {}
    return dict((data.get(node) or {}).get('ros__parameters') or {})


def node_parameter(path, node: str, name: str, default):
    return node_parameters(path, node).get(name, default)


def controller_settings_from_params_file(path, overrides=None):
    """ControllerSettings from flight_controller.yaml (what the node starts with), with
    `overrides` (people's names: angles as `<name>_deg`) on top."""
    from cpg_controller.controller import ControllerSettings
    try:
        params = node_parameters(path, 'flight_controller')
        for key in ('period_s', 'scenario_file', 'use_sim_time'):
            params.pop(key, None)
        settings = ControllerSettings.from_mapping(params)
        return ControllerSettings.from_mapping(overrides, base=settings) if overrides \
            else settings
    except (yaml.YAMLError, ValueError, TypeError, AttributeError) as error:
        raise JobError(f'{path}: {" ".join(str(error).split())}') from None


def controller_settings(config_dir=None, overrides=None):
    """The controller's settings of a config directory (flight_controller.yaml)."""
    return controller_settings_from_params_file(
        config_file(config_root(config_dir), 'flight_controller.yaml'), overrides)


def disturbances_from_params_file(path):
    """The wind and sensor models flight_sim.yaml gives the simulator node (its wind_* and
    sensor_* parameters), for the loop in one process to fly the same."""
    from cpg_flight_sim.disturbances import Disturbances
    try:
        return Disturbances.from_parameters(node_parameters(path, 'flight_sim'))
    except ValueError as error:
        raise JobError(f'{path}: {error}') from None


def network(config_dir=None):
    """The CPG network of cpg_network.yaml, seeded as the node seeds it."""
    from cpg_network.network import default_network
    path = config_file(config_root(config_dir), 'cpg_network.yaml')
    seed = node_parameter(path, 'cpg_network', 'seed', 0)
    return default_network(params_file=path,
                           rng=np.random.default_rng(seed) if seed >= 0 else None)


def vehicle(config_dir=None):
    """The vehicle of vehicle.yaml."""
    from cpg_flight_sim.params import load_vehicle_config
    return load_vehicle_config(str(config_file(config_root(config_dir), 'vehicle.yaml')))


def build_loop(scenario, config_dir=None, *, settings=None, overrides=None, options=None,
               disturbances=None, vehicle_model=None):
    """The ClosedLoop of `scenario` built from the config directory's files.

    settings: instead of flight_controller.yaml's; overrides: people's names on top of
    them; options: LoopOptions; disturbances: instead of flight_sim.yaml's (None: the
    file's); vehicle_model: instead of vehicle.yaml's.
    """
    from cpg_controller.controller import ControllerSettings

    from .closed_loop import ClosedLoop, LoopOptions
    cfg = config_root(config_dir)
    if settings is None:
        settings = controller_settings(cfg)
    if overrides:
        settings = ControllerSettings.from_mapping(overrides, base=settings)
    if disturbances is None:
        disturbances = disturbances_from_params_file(config_file(cfg, 'flight_sim.yaml'))
    return ClosedLoop(scenario=scenario, settings=settings,
                      vehicle=vehicle_model if vehicle_model is not None else vehicle(cfg),
                      network=network(cfg), options=options or LoopOptions(),
                      disturbances=disturbances)


def fly_in_process(scenario, config_dir=None, progress: bool = True, **build):
    """(FlightLog, wall seconds) of the scenario flown in one process from the config
    files, with a progress bar on stderr (`progress=False`: none); `build` as
    `build_loop`'s keywords."""
    from .progress import ProgressBar
    loop = build_loop(scenario, config_dir, **build)
    t0 = time.monotonic()
    if not progress:
        return loop.run(scenario.duration_s), time.monotonic() - t0
    bar = ProgressBar(total=scenario.duration_s, desc=f'{scenario.name} in one process',
                      unit='s sim')
    try:
        log = loop.run(scenario.duration_s, progress=lambda t, T: bar.set(t))
    finally:
        bar.close()
    return log, time.monotonic() - t0
