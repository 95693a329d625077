"""The pure core modules import neither rclpy nor any message package (architecture.md)."""
from cpg_node_common.import_check import loaded_packages

CORE = ('cpg_network.hopf', 'cpg_network.graph', 'cpg_network.network', 'cpg_network.pattern')


def test_core_modules_do_not_import_rclpy():
    assert loaded_packages(CORE, ('rclpy', 'sensor_msgs', 'std_msgs', 'cpg_interfaces',
                                  'diagnostic_msgs', 'rcl_interfaces')) == []
