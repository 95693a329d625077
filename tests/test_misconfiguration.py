"""Every way a user can misconfigure the main job gives one line saying what is wrong and
how to fix it, not a traceback: `python -m cpg_bringup.main_job ...` run as a user would,
as a subprocess, with a broken copy of config/ where a file is the fault.

Cases that start nodes use a 0.5-s scenario and domains 190-197. Every case found by this
suite is fixed (docs/faults.md), so each is a plain assertion; none is skipped.
"""
from __future__ import annotations

import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
BUILT = (ROOT / 'install' / 'cpg_bringup' / 'lib' / 'cpg_bringup' / 'recorder_node').exists()
pytestmark = pytest.mark.skipif(not BUILT, reason='workspace not built: run make build')

SHORT = 'name: short\nduration_s: 0.5\nsettings:\n  mode: gliding\n'


def main_job(tmp_path, *args, domain=190, env=None, timeout=120):
    """(exit code, stdout + stderr) of the main job."""
    argv = [sys.executable, '-m', 'cpg_bringup.main_job', '--no-compare',
            '--out', str(tmp_path / 'runs'), '--domain-id', str(domain), *args]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, **(env or {})), cwd=str(tmp_path))
    return proc.returncode, proc.stdout + proc.stderr


def config_copy(tmp_path) -> pathlib.Path:
    dst = tmp_path / 'config'
    shutil.copytree(ROOT / 'config', dst, symlinks=False)
    (dst / 'scenarios' / 'short.yaml').write_text(SHORT)
    return dst


def error_lines(out: str) -> list:
    """The output without the progress bar and the run-folder note."""
    keep = []
    for line in out.splitlines():
        line = re.sub(r'\x1b\[[0-9;]*m', '', line).strip()
        if not line or line.startswith('run folder:') or ' over ROS ' in line:
            continue
        keep.append(line)
    return keep


def assert_one_line(code, out, *words):
    lines = error_lines(out)
    assert code == 2, out
    assert 'Traceback' not in out, out
    assert len(lines) == 1 and lines[0].startswith('make run: '), out
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def edit(path: pathlib.Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


def test_unknown_scenario(tmp_path):
    line = assert_one_line(*main_job(tmp_path, '--scenario', 'nope'), "'nope'",
                           'paper_flight')
    print(line)


def test_missing_config_folder(tmp_path):
    assert_one_line(*main_job(tmp_path, '--config-dir', str(tmp_path / 'nowhere')),
                    'does not exist')


def test_missing_config_file(tmp_path):
    cfg = config_copy(tmp_path)
    (cfg / 'cpg_network.yaml').unlink()
    assert_one_line(*main_job(tmp_path, '--config-dir', str(cfg), '--scenario', 'short'),
                    'cpg_network.yaml is missing', 'restore it from git')


def test_invalid_scenario_value(tmp_path):
    cfg = config_copy(tmp_path)
    (cfg / 'scenarios' / 'bad.yaml').write_text(SHORT.replace('gliding', 'hover'))
    assert_one_line(*main_job(tmp_path, '--config-dir', str(cfg), '--scenario', 'bad'),
                    "mode = 'hover'", 'gliding')


def test_unknown_scenario_setting(tmp_path):
    cfg = config_copy(tmp_path)
    (cfg / 'scenarios' / 'bad.yaml').write_text(SHORT + '  stepp: 1\n')
    assert_one_line(*main_job(tmp_path, '--config-dir', str(cfg), '--scenario', 'bad'),
                    "unknown controller setting 'stepp'")


def test_scenario_yaml_syntax_error(tmp_path):
    cfg = config_copy(tmp_path)
    (cfg / 'scenarios' / 'bad.yaml').write_text('name: x\nduration_s: [oops\n')
    code, out = main_job(tmp_path, '--config-dir', str(cfg), '--scenario', 'bad')
    assert code == 2 and 'Traceback' not in out, out
    assert len(error_lines(out)) == 1, f'YAML syntax error in more than one line: {out}'
    assert 'bad.yaml' in error_lines(out)[0], out


def test_invalid_node_parameter_in_config(tmp_path, domain=191):
    cfg = config_copy(tmp_path)
    edit(cfg / 'flight_sim.yaml', 'step_s: 0.001', 'step_s: 0.0007')
    assert_one_line(*main_job(tmp_path, '--config-dir', str(cfg), '--scenario', 'short',
                              domain=domain),
                    'node flight_sim exited with code 2', 'odom_rate_hz', 'flight_sim.log')


def test_out_of_range_node_parameter_in_config(tmp_path, domain=192):
    cfg = config_copy(tmp_path)
    edit(cfg / 'cpg_network.yaml', 'frequency_hz: 9.0', 'frequency_hz: -1.0')
    assert_one_line(*main_job(tmp_path, '--config-dir', str(cfg), '--scenario', 'short',
                              domain=domain),
                    'node cpg_network exited', 'frequency_hz out of range')


def test_invalid_vehicle_file(tmp_path, domain=193):
    cfg = config_copy(tmp_path)
    edit(cfg / 'vehicle.yaml', 'mass_kg: 0.3', 'mass_kg: -0.3')
    assert_one_line(*main_job(tmp_path, '--config-dir', str(cfg), '--scenario', 'short',
                              domain=domain),
                    'node flight_sim exited with code 2', 'mass_kg = -0.3 must be > 0')


def test_unknown_node_parameter_in_config(tmp_path, domain=194):
    """A typo in a node's parameter file (stepp_s for step_s)."""
    cfg = config_copy(tmp_path)
    edit(cfg / 'flight_sim.yaml', '    step_s: 0.001', '    stepp_s: 0.002\n    step_s: 0.001')
    code, out = main_job(tmp_path, '--config-dir', str(cfg), '--scenario', 'short',
                         domain=domain)
    assert 'Traceback' not in out, out
    assert_one_line(code, out, 'stepp_s')


def test_unbuilt_workspace(tmp_path):
    """Packages importable but no installed executables on AMENT_PREFIX_PATH."""
    venv = pathlib.Path(sys.prefix)
    code, out = main_job(tmp_path, env={'AMENT_PREFIX_PATH': str(venv)})
    assert_one_line(code, out, 'is not built', 'make build')


def test_unwritable_output_folder(tmp_path):
    code, out = main_job(tmp_path, '--out', '/proc/no-such-folder')
    assert_one_line(code, out, '/proc/no-such-folder')


def test_domain_id_out_of_range(tmp_path):
    code, out = main_job(tmp_path, '--scenario', 'paper_flight', domain=300, timeout=60)
    assert_one_line(code, out, '300')


def test_bad_command_line(tmp_path):
    code, out = main_job(tmp_path, '--bogus')
    assert code == 2 and 'Traceback' not in out
    assert 'unrecognized arguments: --bogus' in out
