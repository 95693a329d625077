"""The workspace is laid out as DESIGN.md says and builds as ROS 2 packages."""
import ast
import os
import pathlib
import xml.etree.ElementTree as ET

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PYTHON_PACKAGES = ['cpg_network', 'cpg_flight_sim', 'cpg_controller', 'cpg_bringup']
EXECUTABLES = {
    'cpg_network': 'cpg_network_node',
    'cpg_flight_sim': 'flight_sim_node',
    'cpg_controller': 'flight_controller_node',
    'cpg_bringup': 'recorder_node',
}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_package_xml_is_ament_python_format_3(package):
    root = ET.parse(ROOT / 'src' / package / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == package
    assert root.find('export/build_type').text == 'ament_python'
    # colcon silently degrades a package with an invalid e-mail to plain python.
    email = root.find('maintainer').get('email')
    assert '.' in email.split('@')[1] and len(email.split('@')[1].split('.')[-1]) >= 2


def test_colcon_identified_every_package_as_ros():
    log = ROOT / 'log' / 'latest_build' / 'logger_all.log'
    if not log.exists():
        pytest.skip('no colcon log: run make build')
    text = log.read_text()
    for package in PYTHON_PACKAGES:
        assert f"'src/{package}' with type 'ros.ament_python'" in text
    assert "'src/cpg_interfaces' with type 'ros.ament_cmake'" in text


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_executable_installed_where_ros2_run_finds_it(package):
    exe = ROOT / 'install' / package / 'lib' / package / EXECUTABLES[package]
    assert exe.exists() and os.access(exe, os.X_OK), f'{exe} missing: run make build'
    marker = ROOT / 'install' / package / 'share' / 'ament_index' / 'resource_index' / 'packages'
    assert (marker / package).exists()


CORE_MODULES = {
    'cpg_network': ['hopf', 'graph', 'network', 'pattern'],
    'cpg_flight_sim': ['frames', 'kinematics', 'aero', 'rigid_body', 'simulator', 'params'],
    'cpg_controller': ['controller', 'scenario'],
}


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


@pytest.mark.parametrize('package', sorted(CORE_MODULES))
def test_cores_import_no_ros(package):
    """Pure core, thin node: the numerics never import rclpy or messages."""
    forbidden = ('rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs',
                 'cpg_interfaces', 'rosgraph_msgs', 'diagnostic_msgs')
    others = set(CORE_MODULES) - {package}
    for module in CORE_MODULES[package]:
        path = ROOT / 'src' / package / package / f'{module}.py'
        if not path.exists():
            continue
        for name in _imports(path):
            top = name.split('.')[0]
            assert top not in forbidden, f'{path.name} imports {name}'
            assert top not in others, f'{path.name} imports {name}: packages meet only on topics'


def test_ros_wheel_paths_fixed():
    """tools/fix_ros_wheel_paths.py left no CMake export pointing at the wheel builder."""
    share = ROOT / '.venv' / 'share'
    bad = [p for p in share.glob('*/cmake/*.cmake') if '/opt/python/' in p.read_text()]
    assert not bad, f'run tools/fix_ros_wheel_paths.py: {bad[:3]}'
