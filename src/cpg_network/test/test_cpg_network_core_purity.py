"""The pure core modules import neither rclpy nor any message package (architecture.md)."""
import subprocess
import sys

CORE = ('cpg_network.hopf', 'cpg_network.graph', 'cpg_network.network', 'cpg_network.pattern')


def test_core_modules_do_not_import_rclpy():
    code = ('import sys\n'
            + ''.join(f'import {m}\n' for m in CORE)
            + "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
              "('rclpy', 'sensor_msgs', 'std_msgs', 'cpg_interfaces', 'diagnostic_msgs', "
              "'rcl_interfaces'))\n"
              'print(bad)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == '[]', out.stdout
