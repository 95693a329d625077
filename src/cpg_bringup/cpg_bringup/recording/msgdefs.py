"""Message definitions for MCAP schemas, in rosbag2's ``ros2msg`` layout.

rosbag2 stores, per message type, the type's ``.msg`` text followed, for each
nested type in breadth-first order without repeats, by a line of 80 ``=``, a
line ``MSG: pkg/msg/Name`` and that type's ``.msg`` text. The ``.msg`` files
are found under ``share/<pkg>/msg/`` of the prefixes in ``AMENT_PREFIX_PATH``
(the venv for the standard messages, ``install/<pkg>`` for the workspace's).

No rclpy import here: the functions work on files only.
"""
from __future__ import annotations

import functools
import json
import os
import re
from pathlib import Path
from typing import Iterable, List, Optional, Tuple

SEPARATOR = '=' * 80

PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
})


class DefinitionNotFound(LookupError):
    """A message type's ``.msg`` file is in none of the ament prefixes."""


def _prefixes() -> List[Path]:
    return [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]


def normalize_type(type_name: str) -> str:
    """``pkg/Name`` or ``pkg/msg/Name`` -> ``pkg/msg/Name``."""
    parts = type_name.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3:
        return type_name
    raise ValueError(f'not a message type name: {type_name!r} (expected pkg/msg/Name)')


@functools.lru_cache(maxsize=None)
def find_msg_file(type_name: str, prefixes: Optional[Tuple[str, ...]] = None) -> Path:
    """Path of the ``.msg`` file for ``pkg/msg/Name`` in the ament prefixes."""
    pkg, kind, name = normalize_type(type_name).split('/')
    roots = [Path(p) for p in prefixes] if prefixes else _prefixes()
    for root in roots:
        candidate = root / 'share' / pkg / kind / f'{name}.msg'
        if candidate.is_file():
            return candidate
    raise DefinitionNotFound(
        f'no {pkg}/{kind}/{name}.msg under share/ of AMENT_PREFIX_PATH '
        f'({os.pathsep.join(str(r) for r in roots) or "unset"}); source env.sh '
        f'and make sure package {pkg} is built/installed')


def _field_types(msg_text: str, own_pkg: str) -> Iterable[str]:
    """Yield the complex (non-primitive) field types of a ``.msg`` text as pkg/msg/Name."""
    for raw in msg_text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2:
            continue
        ftype = re.sub(r'\[.*?\]$', '', tokens[0])  # strip [], [N], [<=N]
        ftype = re.sub(r'<=\d+$', '', ftype)  # bounded string<=N
        if '=' in tokens[1] or (len(tokens) > 2 and tokens[2].startswith('=')):
            continue  # constant: TYPE NAME=value
        if ftype in PRIMITIVES:
            continue
        if ftype == 'Header':
            yield 'std_msgs/msg/Header'
        elif '/' in ftype:
            yield normalize_type(ftype)
        else:
            yield f'{own_pkg}/msg/{ftype}'


@functools.lru_cache(maxsize=None)
def full_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``type_name`` with all nested definitions."""
    root = normalize_type(type_name)
    root_text = find_msg_file(root).read_text()
    parts = [root_text.rstrip('\n')]
    seen = {root}
    queue = list(_field_types(root_text, root.split('/')[0]))
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = find_msg_file(dep).read_text()
        parts.append(f'{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}')
        queue.extend(_field_types(text, dep.split('/')[0]))
    return '\n'.join(parts) + '\n'


@functools.lru_cache(maxsize=None)
def has_header(type_name: str) -> bool:
    """True if the type's first field is ``std_msgs/Header header`` (stamp at CDR offset 4)."""
    text = find_msg_file(normalize_type(type_name)).read_text()
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        return tokens[0] in ('std_msgs/Header', 'std_msgs/msg/Header', 'Header')
    return False


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash from the type's ``.json`` beside its ``.msg`` ('' if absent)."""
    try:
        path = find_msg_file(normalize_type(type_name)).with_suffix('.json')
        data = json.loads(path.read_text())
        for entry in data.get('type_hashes', []):
            if entry.get('type_name') == normalize_type(type_name):
                return entry.get('hash_string', '')
    except (OSError, ValueError, LookupError):
        pass
    return ''
