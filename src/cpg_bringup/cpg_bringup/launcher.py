"""A small process launcher for the stack's nodes (there is no launch_ros here).

Each node runs from its installed executable ``<prefix>/lib/<pkg>/<exe>`` (the
place ``ros2 run`` looks, found through ``AMENT_PREFIX_PATH``) as a subprocess
in its own process group, with stdout and stderr in ``<run_dir>/logs/<name>.log``::

    from cpg_bringup.launcher import Launcher, NodeSpec, GraphProbe

    with Launcher('runs/x', env={'ROS_DOMAIN_ID': '42'}) as launcher:
        launcher.start(NodeSpec('cpg_bringup', 'recorder_node', name='recorder',
                                parameters={'output': 'runs/x/recording'}, stop_order=100))
        with launcher.graph() as g:
            launcher.wait_until(lambda: g.has_node('/recorder'), 10, 'recorder up')
        launcher.start(NodeSpec('cpg_flight_sim', 'flight_sim_node',
                                params_files=['config/flight_sim.yaml']))
        launcher.wait_until(lambda: done(), timeout=120)   # raises NodeDied if a node dies
    # leaving the block (normally, on an exception or on Ctrl-C) stops every node:
    # SIGINT, then SIGTERM, then SIGKILL, lowest stop_order first (the recorder last).

See docs/launcher.md.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence

__all__ = ['GraphProbe', 'LaunchError', 'Launcher', 'NodeDied', 'NodeSpec',
           'RECORDER_STOP_ORDER', 'recorder_spec', 'resolve_executable']

RECORDER_STOP_ORDER = 100  # the recorder stops after every node it records


class LaunchError(RuntimeError):
    """A node cannot be started (unbuilt package, missing executable, bad spec): one line."""


class NodeDied(RuntimeError):
    """A node exited while the run needed it."""

    def __init__(self, name: str, exit_code: int, log_path: Path, tail: str = ''):
        self.name, self.exit_code, self.log_path = name, exit_code, Path(log_path)
        how = (f'was killed by {signal.Signals(-exit_code).name}' if exit_code < 0
               else f'exited with code {exit_code}')
        msg = f'node {name} {how}; log: {log_path}'
        if tail:
            msg += f'; last log line: {tail}'
        super().__init__(msg)


@dataclass(frozen=True)
class NodeSpec:
    """How to start one node.

    :param package, executable: run ``<prefix>/lib/<package>/<executable>``.
    :param name: node name (``-r __node:=name``) and log file name; default: the executable.
    :param namespace: ``-r __ns:=namespace``.
    :param params_files: ``--params-file`` each, in order.
    :param parameters: ``-p name:=value`` each (values formatted as YAML scalars).
    :param remaps: ``-r from:=to`` each.
    :param ros_args: more arguments after ``--ros-args``.
    :param args: arguments before ``--ros-args``.
    :param env: environment variables for this node only.
    :param stop_order: nodes stop in increasing order (the recorder: high, so it stops last).
    :param command: run this argv instead of resolving package/executable (stand-ins, tools);
        ROS arguments are appended after it all the same.
    :param set_node_name: add ``-r __node:=name`` (off for processes that hold several nodes).
    """

    package: str
    executable: str
    name: Optional[str] = None
    namespace: Optional[str] = None
    params_files: Sequence[str] = ()
    parameters: Mapping[str, object] = field(default_factory=dict)
    remaps: Mapping[str, str] = field(default_factory=dict)
    ros_args: Sequence[str] = ()
    args: Sequence[str] = ()
    env: Mapping[str, str] = field(default_factory=dict)
    stop_order: int = 0
    command: Optional[Sequence[str]] = None
    set_node_name: bool = True

    @property
    def label(self) -> str:
        return self.name or self.executable

    def argv(self, executable_path: Optional[Path] = None) -> List[str]:
        base = list(self.command) if self.command else [str(executable_path)]
        argv = base + list(self.args)
        ros: List[str] = []
        if self.name and self.set_node_name:
            ros += ['-r', f'__node:={self.name}']
        if self.namespace:
            ros += ['-r', f'__ns:={self.namespace}']
        for path in self.params_files:
            if not Path(path).is_file():
                raise LaunchError(f'parameter file {path} for node {self.label} does not exist')
            ros += ['--params-file', str(path)]
        for key, value in self.parameters.items():
            ros += ['-p', f'{key}:={_yaml_scalar(value)}']
        for src, dst in self.remaps.items():
            ros += ['-r', f'{src}:={dst}']
        ros += list(self.ros_args)
        if ros:
            argv += ['--ros-args'] + ros
        return argv


def recorder_spec(output, params_file='config/recorder.yaml', name: str = 'recorder',
                  **parameters) -> 'NodeSpec':
    """The NodeSpec of ``cpg_bringup``'s recorder writing the bag directory ``output``.

    ``params_file`` is used if it exists (relative to the working directory, or give
    an absolute path; None: none); ``parameters`` override it (for instance
    ``preset_topics=['/odom=nav_msgs/msg/Odometry@best_effort']``). It stops last
    (``stop_order`` RECORDER_STOP_ORDER), so it records the end of the run.
    """
    files = [str(params_file)] if params_file and Path(params_file).is_file() else []
    return NodeSpec('cpg_bringup', 'recorder_node', name=name, params_files=files,
                    parameters={'output': str(output), **parameters},
                    stop_order=RECORDER_STOP_ORDER)


def _yaml_scalar(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_yaml_scalar(v) if not isinstance(v, str)
                               else "'" + v.replace("'", "''") + "'" for v in value) + ']'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'" if value == '' or ':' in value else value
    return repr(value)


def _prefixes(env: Optional[Mapping[str, str]] = None) -> List[Path]:
    raw = (env if env is not None else os.environ).get('AMENT_PREFIX_PATH', '')
    return [Path(p) for p in raw.split(os.pathsep) if p]


def resolve_executable(package: str, executable: str,
                       env: Optional[Mapping[str, str]] = None) -> Path:
    """``<prefix>/lib/<package>/<executable>`` for the first prefix that has the package.

    Raises LaunchError with one line saying what to do if the package or the
    executable is not there.
    """
    prefixes = _prefixes(env)
    if not prefixes:
        raise LaunchError('AMENT_PREFIX_PATH is not set: run `source env.sh` '
                          '(after `make build`)')
    for prefix in prefixes:
        marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
        if not marker.exists():
            continue
        exe = prefix / 'lib' / package / executable
        if exe.is_file() and os.access(exe, os.X_OK):
            return exe
        have = sorted(p.name for p in (prefix / 'lib' / package).glob('*')) \
            if (prefix / 'lib' / package).is_dir() else []
        raise LaunchError(f'package {package} has no executable {executable} in '
                          f'{prefix / "lib" / package} (has: {", ".join(have) or "none"}): '
                          f'run `make build`')
    raise LaunchError(f'package {package} is not built: run `make build`')


class _Proc:
    def __init__(self, spec: NodeSpec, popen: subprocess.Popen, log_path: Path, log_file):
        self.spec, self.popen, self.log_path, self.log_file = spec, popen, log_path, log_file
        self.stopping = False
        self.started = time.monotonic()

    @property
    def name(self) -> str:
        return self.spec.label

    def poll(self) -> Optional[int]:
        return self.popen.poll()


class Launcher:
    """Start node processes, watch them, stop them in order.

    :param run_dir: the run folder; logs go to ``run_dir/logs/<name>.log``.
    :param env: variables added to the inherited environment of every node (for
        instance ``ROS_DOMAIN_ID``); ``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaults to
        ``LOCALHOST`` when neither the caller nor the environment sets it.
    :param sigint_timeout_s: how long a node has to exit after SIGINT before SIGTERM.
    :param sigterm_timeout_s: how long after SIGTERM before SIGKILL.
    """

    def __init__(self, run_dir, env: Optional[Mapping[str, str]] = None,
                 sigint_timeout_s: float = 10.0, sigterm_timeout_s: float = 3.0):
        self.run_dir = Path(run_dir)
        self.log_dir = self.run_dir / 'logs'
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ)
        self.env.update({k: str(v) for k, v in (env or {}).items()})
        self.env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.env.setdefault('PYTHONUNBUFFERED', '1')
        self.sigint_timeout_s = sigint_timeout_s
        self.sigterm_timeout_s = sigterm_timeout_s
        self.procs: Dict[str, _Proc] = {}
        self.exit_codes: Dict[str, int] = {}
        self._old_sigterm = None

    # -- context -------------------------------------------------------------------------
    def __enter__(self) -> 'Launcher':
        if threading.current_thread() is threading.main_thread():
            # SIGTERM to the parent (a CI timeout, `kill`) must also stop the nodes, which
            # live in their own process groups and would otherwise be left running.
            self._old_sigterm = signal.signal(signal.SIGTERM, _raise_terminated)
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            self.stop_all()
        finally:
            if self._old_sigterm is not None:
                signal.signal(signal.SIGTERM, self._old_sigterm)
                self._old_sigterm = None
        return False

    # -- start ---------------------------------------------------------------------------
    def start(self, spec: NodeSpec) -> _Proc:
        """Start ``spec``'s process; raises LaunchError if it cannot be started."""
        name = spec.label
        if name in self.procs and self.procs[name].poll() is None:
            raise LaunchError(f'a node named {name} is already running in this launcher')
        env = dict(self.env)
        env.update({k: str(v) for k, v in spec.env.items()})
        exe = None if spec.command else resolve_executable(spec.package, spec.executable, env)
        argv = spec.argv(exe)
        log_path = self.log_dir / f'{name}.log'
        log_file = open(log_path, 'ab', buffering=0)
        log_file.write(f'# {time.strftime("%Y-%m-%dT%H:%M:%S")} started: '
                       f'{" ".join(argv)}\n'.encode())
        try:
            popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log_file,
                                     stderr=subprocess.STDOUT, env=env,
                                     cwd=str(Path.cwd()), start_new_session=True)
        except OSError as exc:
            log_file.close()
            raise LaunchError(f'cannot start node {name} ({argv[0]}): {exc}')
        proc = _Proc(spec, popen, log_path, log_file)
        self.procs[name] = proc
        self.exit_codes.pop(name, None)
        return proc

    # -- watch ---------------------------------------------------------------------------
    def check(self) -> None:
        """Raise NodeDied for the first node that exited without being asked to."""
        for proc in self.procs.values():
            code = proc.poll()
            if code is not None and not proc.stopping:
                proc.stopping = True  # report once
                self.exit_codes[proc.name] = code
                raise NodeDied(proc.name, code, proc.log_path, _last_line(proc.log_path))

    def running(self) -> List[str]:
        return [p.name for p in self.procs.values() if p.poll() is None]

    def is_running(self, name: str) -> bool:
        return name in self.procs and self.procs[name].poll() is None

    def log_path(self, name: str) -> Path:
        return self.procs[name].log_path

    def wait_until(self, predicate: Callable[[], bool], timeout: float,
                   description: str = 'condition', period: float = 0.05) -> None:
        """Wait until ``predicate()`` is true, calling ``check()`` meanwhile.

        Raises NodeDied if a node dies first, TimeoutError after ``timeout`` seconds.
        """
        deadline = time.monotonic() + timeout
        while True:
            self.check()
            if predicate():
                return
            if time.monotonic() >= deadline:
                raise TimeoutError(f'{description} not reached within {timeout:g} s '
                                   f'(running: {", ".join(self.running()) or "none"}; '
                                   f'logs in {self.log_dir})')
            time.sleep(period)

    def wait_for_exit(self, name: str, timeout: float) -> int:
        """Wait for a node expected to finish by itself; returns its exit code.

        Other nodes dying meanwhile raise NodeDied; TimeoutError after ``timeout``.
        """
        proc = self.procs[name]
        proc.stopping = True  # its own exit is expected
        self.wait_until(lambda: proc.poll() is not None, timeout, f'exit of {name}')
        self.exit_codes[name] = proc.poll()
        return self.exit_codes[name]

    # -- stop ----------------------------------------------------------------------------
    def stop(self, name: str) -> int:
        """Stop one node (SIGINT, then SIGTERM, then SIGKILL); returns its exit code."""
        self._stop_group([self.procs[name]])
        return self.exit_codes[name]

    def stop_all(self) -> Dict[str, int]:
        """Stop every node, lowest ``stop_order`` first (latest started first within one order).

        Returns the exit code of every node started (negative: killed by that signal).
        """
        procs = list(self.procs.values())
        orders = sorted({p.spec.stop_order for p in procs})
        for order in orders:
            group = [p for p in reversed(procs) if p.spec.stop_order == order]
            try:
                self._stop_group(group)
            except KeyboardInterrupt:
                # a second Ctrl-C: no more patience, kill what is left, then go on
                for p in procs:
                    _signal_group(p, signal.SIGKILL)
                    p.stopping = True
        for p in procs:
            if p.poll() is None:  # pragma: no cover - only after a second Ctrl-C
                _signal_group(p, signal.SIGKILL)
                p.popen.wait(5)
            self.exit_codes[p.name] = p.poll()
            if not p.log_file.closed:
                p.log_file.close()
        return dict(self.exit_codes)

    def _stop_group(self, group: Sequence[_Proc]) -> None:
        for p in group:
            p.stopping = True
        for sig, timeout in ((signal.SIGINT, self.sigint_timeout_s),
                             (signal.SIGTERM, self.sigterm_timeout_s),
                             (signal.SIGKILL, 5.0)):
            alive = [p for p in group if p.poll() is None]
            if not alive:
                break
            for p in alive:
                if sig != signal.SIGINT:
                    _note(p, f'did not exit after the previous signal; sending {sig.name}')
                _signal_group(p, sig)
            deadline = time.monotonic() + timeout
            while any(p.poll() is None for p in alive) and time.monotonic() < deadline:
                time.sleep(0.02)
        for p in group:
            if p.poll() is None:
                p.popen.wait(5)
            self.exit_codes[p.name] = p.poll()

    # -- graph ---------------------------------------------------------------------------
    def graph(self) -> 'GraphProbe':
        """A GraphProbe in the nodes' domain and discovery settings (use as a context)."""
        return GraphProbe(env=self.env)


class _Terminated(KeyboardInterrupt):
    """SIGTERM to the launcher's process, handled like Ctrl-C (stop every node)."""


def _raise_terminated(signum, frame):
    raise _Terminated('SIGTERM')


def _signal_group(proc: _Proc, sig) -> None:
    try:
        os.killpg(proc.popen.pid, sig)
    except ProcessLookupError:
        pass
    except PermissionError:  # pragma: no cover
        proc.popen.send_signal(sig)


def _note(proc: _Proc, text: str) -> None:
    try:
        proc.log_file.write(f'# launcher: {text}\n'.encode())
    except (OSError, ValueError):
        pass


def _last_line(path: Path) -> str:
    try:
        with open(path, 'rb') as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 4096))
            lines = [ln for ln in f.read().decode(errors='replace').splitlines()
                     if ln.strip() and not ln.startswith('# ')]
        return lines[-1].strip()[:300] if lines else ''
    except OSError:
        return ''


class GraphProbe:
    """A short-lived rclpy node, in a context of its own, for questions about the ROS graph.

    Use as a context manager. ``env`` gives ``ROS_DOMAIN_ID`` and the discovery
    variables (default: this process's environment)::

        with GraphProbe() as g:
            g.wait_for_node('/recorder', timeout=10)
            g.wait_for_subscription('/odom', node='recorder', timeout=10)
    """

    _DISCOVERY_VARS = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS',
                       'FASTRTPS_DEFAULT_PROFILES_FILE', 'RMW_IMPLEMENTATION',
                       'ROS_LOCALHOST_ONLY')

    def __init__(self, env: Optional[Mapping[str, str]] = None, node_name: str = None):
        self._env = dict(env if env is not None else os.environ)
        self._name = node_name or f'graph_probe_{os.getpid()}'
        self.context = None
        self.node = None

    def __enter__(self) -> 'GraphProbe':
        import rclpy
        from rclpy.context import Context
        saved = {k: os.environ.get(k) for k in self._DISCOVERY_VARS}
        try:
            for k in self._DISCOVERY_VARS:  # rcl reads these at init
                if k in self._env:
                    os.environ[k] = self._env[k]
            self.context = Context()
            domain = self._env.get('ROS_DOMAIN_ID')
            rclpy.init(context=self.context, domain_id=int(domain) if domain else None,
                       signal_handler_options=_no_signal_handlers())
            self.node = rclpy.create_node(self._name, context=self.context,
                                          start_parameter_services=False,
                                          enable_rosout=False)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        return self

    def __exit__(self, *exc):
        import rclpy
        if self.node is not None:
            self.node.destroy_node()
        if self.context is not None:
            rclpy.try_shutdown(context=self.context)
        return False

    # queries
    def node_names(self) -> List[str]:
        """Fully qualified names of the nodes in the graph (this probe excluded)."""
        names = []
        for name, ns in self.node.get_node_names_and_namespaces():
            full = (ns.rstrip('/') + '/' + name) if ns else '/' + name
            if name != self._name:
                names.append(full)
        return names

    def has_node(self, name: str) -> bool:
        full = name if name.startswith('/') else '/' + name
        return full in self.node_names()

    def topics(self) -> Dict[str, List[str]]:
        return dict(self.node.get_topic_names_and_types())

    def publishers(self, topic: str) -> List[str]:
        """Node names publishing ``topic``."""
        return [i.node_name for i in self.node.get_publishers_info_by_topic(topic)]

    def subscribers(self, topic: str) -> List[str]:
        """Node names subscribed to ``topic``."""
        return [i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)]

    # waits
    def _wait(self, predicate, timeout, what, check=None):
        deadline = time.monotonic() + timeout
        while not predicate():
            if check is not None:
                check()
            if time.monotonic() >= deadline:
                raise TimeoutError(f'{what} not seen in the graph within {timeout:g} s '
                                   f'(domain {self._env.get("ROS_DOMAIN_ID", "0")})')
            time.sleep(0.05)

    def wait_for_node(self, name: str, timeout: float = 10.0, check=None) -> None:
        self._wait(lambda: self.has_node(name), timeout, f'node {name}', check)

    def wait_for_topic(self, topic: str, timeout: float = 10.0, check=None) -> None:
        """Wait until ``topic`` has at least one publisher."""
        self._wait(lambda: bool(self.publishers(topic)), timeout,
                   f'a publisher on {topic}', check)

    def wait_for_subscription(self, topic: str, node: Optional[str] = None,
                              timeout: float = 10.0, check=None) -> None:
        """Wait until ``node`` (any node if None) subscribes to ``topic``."""
        def ok():
            subs = self.subscribers(topic)
            return bool(subs) if node is None else node.lstrip('/').split('/')[-1] in subs
        self._wait(ok, timeout, f'a subscription of {node or "any node"} to {topic}', check)


def _no_signal_handlers():
    from rclpy.signals import SignalHandlerOptions
    return SignalHandlerOptions.NO


def main(argv: Optional[Sequence[str]] = None) -> int:  # pragma: no cover - thin CLI
    """``python -m cpg_bringup.launcher PKG EXE [ROS ARGS...]``: resolve and run one node."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 2:
        print('usage: python -m cpg_bringup.launcher PACKAGE EXECUTABLE [args...]',
              file=sys.stderr)
        return 2
    try:
        exe = resolve_executable(argv[0], argv[1])
    except LaunchError as exc:
        print(f'launcher: error: {exc}', file=sys.stderr)
        return 2
    os.execv(str(exe), [str(exe)] + argv[2:])


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
