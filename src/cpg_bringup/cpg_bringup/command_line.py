"""The conventions every command of the workspace follows, in one place.

- A scenario is given as a name in `<config>/scenarios/` (`paper_flight`) or as a path to
  a YAML file; `scenario_path` resolves both, and an unknown one is a one-line error that
  lists the names there are.
- The ROS domain of a command that starts nodes: `--domain-id N` if given, else an
  exported `ROS_DOMAIN_ID` (`env.sh` exports 42 unless one is set), else a domain of its
  own (`ros_domain_id`).
- Outputs go under `runs/` of the workspace unless `--out` says otherwise
  (`default_out`).
"""
from __future__ import annotations

import os
import pathlib


class JobError(RuntimeError):
    """A misconfiguration or a failed run: one line for a person, saying what to do."""


class UnknownScenario(ValueError):
    """Neither a file nor a scenario name; the message lists the names there are."""


def workspace_root() -> pathlib.Path:
    """The workspace (`CPG_FLIGHT_ROOT`, which `env.sh` sets; else the current folder)."""
    return pathlib.Path(os.environ.get('CPG_FLIGHT_ROOT') or pathlib.Path.cwd())


def default_out(*parts: str) -> pathlib.Path:
    """`<workspace>/runs/<parts...>`: where a command writes unless given `--out`."""
    return workspace_root().joinpath('runs', *parts)


def scenario_names(config_dir) -> list:
    """The scenario names in `<config_dir>/scenarios/`, sorted."""
    return sorted(p.stem for p in (pathlib.Path(config_dir) / 'scenarios').glob('*.yaml'))


def scenario_path(name_or_path, config_dir) -> pathlib.Path:
    """The YAML file of a scenario given by name or by path.

    A `.yaml`/`.yml` path that exists is taken as it is; a bare name (a trailing `.yaml`
    allowed) is looked up as `<config_dir>/scenarios/<name>.yaml`. Raises UnknownScenario,
    one line naming the scenarios there are.
    """
    p = pathlib.Path(name_or_path)
    yaml_suffix = p.suffix in ('.yaml', '.yml')
    if yaml_suffix and p.is_file():
        return p
    scenarios = pathlib.Path(config_dir) / 'scenarios'
    candidate = scenarios / f'{p.stem if yaml_suffix else p.name}.yaml'
    if len(p.parts) == 1 and candidate.is_file():
        return candidate
    known = scenario_names(config_dir)
    raise UnknownScenario(f'unknown scenario {str(name_or_path)!r}: not a file and not one of '
                          f'{", ".join(known) or "(none)"} in {scenarios}')


def ros_domain_id(explicit: int | None, fallback: int) -> int:
    """The ROS domain of a run: `explicit` (a `--domain-id`), else the exported
    `ROS_DOMAIN_ID`, else `fallback`. Raises ValueError (one line) outside 0-232."""
    if explicit is not None:
        value, source = explicit, f'--domain-id {explicit}'
    elif os.environ.get('ROS_DOMAIN_ID', '').strip():
        text = os.environ['ROS_DOMAIN_ID'].strip()
        source = f'ROS_DOMAIN_ID={text}'
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f'{source}: a ROS domain is an integer 0-232; export another '
                             'or pass --domain-id') from None
    else:
        return int(fallback)
    if not 0 <= value <= 232:
        raise ValueError(f'{source}: ROS_DOMAIN_ID must be 0-232 (Fast DDS maps it to UDP '
                         'ports); export another or pass --domain-id')
    return int(value)
