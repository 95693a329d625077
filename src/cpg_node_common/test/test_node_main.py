"""node_main.run: the three nodes' main(), with a stand-in rclpy (no ROS started): exit
codes, the printed lines the main job parses, destroy and shutdown on every way out."""
import json
import types

import pytest
from rclpy.executors import ExternalShutdownException

from cpg_node_common import node_main


class FakeRclpy:
    def __init__(self, spin_raises=None, ok=True):
        self.calls, self.spin_raises, self._ok = [], spin_raises, ok

    def init(self, args=None):
        self.calls.append(('init', args))

    def spin(self, node):
        self.calls.append(('spin', node.name))
        if self.spin_raises is not None:
            raise self.spin_raises

    def ok(self, context=None):
        return self._ok

    def try_shutdown(self):
        self.calls.append(('try_shutdown',))


class FakeNode:
    def __init__(self, log):
        self.name, self.context, self.log = 'fake', object(), log
        self.published_counts = {'/odom': 3, '/clock': 0}

    def destroy_node(self):
        self.log.append(('destroy',))


def start(monkeypatch, capsys, spin_raises=None, ok=True, factory_raises=None, **kw):
    fake = FakeRclpy(spin_raises, ok)
    monkeypatch.setattr(node_main, 'rclpy', fake)

    def factory():
        if factory_raises is not None:
            raise factory_raises
        return FakeNode(fake.calls)
    code = 0
    try:
        node_main.run(factory, 'x_node', ['--ros-args'], **kw)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().out.splitlines(), fake.calls


@pytest.mark.parametrize('stop', [KeyboardInterrupt(), ExternalShutdownException()])
def test_a_stop_prints_the_counts_then_destroys_and_shuts_down(monkeypatch, capsys, stop):
    code, out, calls = start(monkeypatch, capsys, spin_raises=stop)
    assert code == 0
    assert out == ['published_counts ' + json.dumps({'/odom': 3, '/clock': 0})]
    assert calls == [('init', ['--ros-args']), ('spin', 'fake'), ('destroy',),
                     ('try_shutdown',)]


def test_an_invalid_configuration_is_one_line_and_exit_code_2(monkeypatch, capsys):
    code, out, calls = start(monkeypatch, capsys, factory_raises=ValueError('step_s = 0'))
    assert code == 2 and out == ['x_node: invalid configuration: step_s = 0']
    assert calls == [('init', ['--ros-args']), ('try_shutdown',)]     # no node to destroy
    code, out, _ = start(monkeypatch, capsys, factory_raises=ValueError('bad scenario'),
                         invalid_prefix='')
    assert code == 2 and out == ['x_node: bad scenario']


def test_a_value_error_while_spinning_also_exits_2_after_the_counts(monkeypatch, capsys):
    code, out, calls = start(monkeypatch, capsys, spin_raises=ValueError('late'))
    assert code == 2
    assert out[0] == 'x_node: invalid configuration: late'
    assert out[1].startswith('published_counts ')
    assert calls[-2:] == [('destroy',), ('try_shutdown',)]


def test_other_errors_are_benign_only_once_the_context_is_shut_down(monkeypatch, capsys):
    err = RuntimeError('rcl error after SIGTERM')
    code, out, calls = start(monkeypatch, capsys, spin_raises=err, ok=False)
    assert code == 0 and out[0].startswith('published_counts ')
    with pytest.raises(RuntimeError):
        start(monkeypatch, capsys, spin_raises=err, ok=True)
    with pytest.raises(RuntimeError):
        start(monkeypatch, capsys, spin_raises=err, ok=False, shutdown_errors_benign=False)
    out = capsys.readouterr().out
    assert out.count('published_counts ') == 2          # printed on the way out anyway


def test_the_three_nodes_main_use_it():
    """Each node's main() is run() with its executable's name (read from the sources, so
    that nothing starts here)."""
    import ast
    import pathlib
    src = pathlib.Path(__file__).resolve().parents[2]
    for pkg, exe in (('cpg_flight_sim', 'flight_sim_node'), ('cpg_network', 'cpg_network_node'),
                     ('cpg_controller', 'flight_controller_node')):
        tree = ast.parse((src / pkg / pkg / 'node.py').read_text())
        main = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == 'main')
        calls = [n for n in ast.walk(main) if isinstance(n, ast.Call)
                 and isinstance(n.func, ast.Name) and n.func.id == 'run']
        assert len(calls) == 1 and calls[0].args[1].value == exe, pkg
    assert isinstance(node_main.rclpy, types.ModuleType)
