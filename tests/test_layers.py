"""The workspace's layers (docs/architecture.md): every import, module level or inside a
function, goes down, never up or sideways into another room of the same layer; no two
packages import each other, directly or round a loop; nothing imports the main job.

Read from the sources with `ast` (nothing is imported), so a new import against the
layers fails here whether or not any test runs the code that makes it.
"""
from __future__ import annotations

import ast
import collections
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'

# (layer, room, module prefixes): a module is in the room of its longest prefix. Inside a
# room imports are free; between rooms they go to a lower layer only.
ROOMS = [
    (0, 'node edge', ['cpg_node_common']),
    # The node packages: each a core (no rclpy) and its node; they meet only on topics.
    (1, 'simulator', ['cpg_flight_sim']),
    (1, 'cpg', ['cpg_network']),
    (1, 'controller', ['cpg_controller']),
    # What every command shares: conventions, progress, the sweep layer, recording,
    # starting processes.
    (2, 'common', ['cpg_bringup', 'cpg_bringup.command_line', 'cpg_bringup.progress',
                   'cpg_bringup.sweep', 'cpg_bringup.recording', 'cpg_bringup.launcher',
                   'cpg_bringup.private_node']),
    # The closed loop in one process, built from config/.
    (3, 'loop', ['cpg_bringup.closed_loop', 'cpg_bringup.flightlog',
                 'cpg_bringup.loop_config']),
    # Periodic orbits (trim, Floquet, Appendix A); the paper's analyses.
    (4, 'orbits', ['cpg_bringup.orbits']),
    (4, 'analysis', ['cpg_bringup.analysis']),
    # Design: gain searches, per-beat LQR, the envelope.
    (5, 'design', ['cpg_bringup.gains']),
    # Studies over many flights.
    (6, 'studies', ['cpg_bringup.studies', 'cpg_bringup.commanded']),
    # Commands and programs on top.
    (7, 'apps', ['cpg_bringup.main_job', 'cpg_bringup.ros_flight', 'cpg_bringup.run_summary',
                 'cpg_bringup.bench', 'cpg_bringup.hil_bench', 'cpg_bringup.profile_loop',
                 'cpg_bringup.docs_tables', 'cpg_bringup.live_view', 'cpg_bringup.viz',
                 'cpg_bringup.param_cli', 'cpg_bringup.pingpong', 'cpg_bringup.recorder_node',
                 'cpg_bringup.contract_table', 'cpg_bringup.recording.bench', 'cpg_gym']),
]
PREFIX_ROOM = {prefix: name for _, name, prefixes in ROOMS for prefix in prefixes}
LAYER = {name: layer for layer, name, _ in ROOMS}


def modules() -> dict:
    """{module name: path} of every package's sources (tests excluded)."""
    out = {}
    for init in SRC.glob('*/*/__init__.py'):
        pkg_dir = init.parent
        for p in pkg_dir.rglob('*.py'):
            name = '.'.join(p.relative_to(pkg_dir.parent).with_suffix('').parts)
            out[name.removesuffix('.__init__')] = p
    return out


def imports(name: str, path: pathlib.Path, known) -> set:
    """The workspace modules `name` imports, anywhere in it."""
    pkg = name if path.name == '__init__.py' else name.rpartition('.')[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split('.')[:len(pkg.split('.')) - node.level + 1]
                module = '.'.join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ''
            targets = [module] + [f'{module}.{a.name}' for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition('.')[0]
            if t and t != name:
                found.add(t)
    return found


def room(module: str) -> str:
    best = max((p for p in PREFIX_ROOM if module == p or module.startswith(p + '.')),
               key=len, default=None)
    assert best is not None, f'{module}: in no room of tests/test_layers.py; add it there'
    return PREFIX_ROOM[best]


def graph():
    mods = modules()
    return mods, {m: imports(m, p, mods) for m, p in mods.items()}


def test_every_module_has_a_room():
    mods, _ = graph()
    assert len(mods) > 100
    for m in mods:
        room(m)


def test_imports_go_down_the_layers():
    _, edges = graph()
    wrong = []
    for a, targets in edges.items():
        ra = room(a)
        for b in targets:
            rb = room(b)
            la, lb = LAYER[ra], LAYER[rb]
            if ra == rb or lb < la:
                continue
            wrong.append(f'{a} (layer {la}, {ra}) imports {b} (layer {lb}, {rb})')
    assert not wrong, '\n'.join(wrong)


def test_nothing_imports_the_main_job():
    _, edges = graph()
    assert not [a for a, t in edges.items() if 'cpg_bringup.main_job' in t]


def test_no_package_imports_round_a_loop():
    """Packages (and subpackages) as nodes: the import graph between them has no cycle."""
    mods, edges = graph()

    def package(m):
        p = mods[m]
        return m if p.name == '__init__.py' else m.rpartition('.')[0] or m

    pkg_edges = collections.defaultdict(set)
    for a, targets in edges.items():
        for b in targets:
            pa, pb = package(a), package(b)
            # A package's own __init__ and its modules are one node; so is a parent
            # package importing its child (the child is inside it).
            if pa != pb and not pa.startswith(pb + '.') and not pb.startswith(pa + '.'):
                pkg_edges[pa].add(pb)
    # Tarjan's strongly connected components.
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in pkg_edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in list(pkg_edges):
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_a_wrong_import_is_caught(tmp_path):
    """The check itself: a module of a lower layer importing a higher one is reported."""
    src = tmp_path / 'cpg_bringup' / 'cpg_bringup'
    (src / 'orbits').mkdir(parents=True)
    (src / '__init__.py').write_text('')
    (src / 'orbits' / '__init__.py').write_text('')
    (src / 'orbits' / 'x.py').write_text('def f():\n    from ..gains import y\n')
    (src / 'gains').mkdir()
    (src / 'gains' / '__init__.py').write_text('')
    (src / 'gains' / 'y.py').write_text('')
    mods = {'cpg_bringup': src / '__init__.py', 'cpg_bringup.orbits': src / 'orbits' / '__init__.py',
            'cpg_bringup.orbits.x': src / 'orbits' / 'x.py',
            'cpg_bringup.gains': src / 'gains' / '__init__.py',
            'cpg_bringup.gains.y': src / 'gains' / 'y.py'}
    found = imports('cpg_bringup.orbits.x', mods['cpg_bringup.orbits.x'], mods)
    assert 'cpg_bringup.gains.y' in found
    assert LAYER[room('cpg_bringup.gains.y')] > LAYER[room('cpg_bringup.orbits.x')]
