"""Read a recording (bag directory or ``.mcap`` file) into numpy arrays per topic and field.

    from cpg_bringup.recording.reader import load
    tables = load('runs/x/recording')          # or a single .mcap file
    js = tables['/joint_commands']
    js.t                      # (N,) header.stamp [s] (log time if the type has no header)
    js['position']            # (N, 6) float64; js.columns['position'] = the joint names
    js.column('position', 'right_flap')        # (N,)
    tables['/odom']['pose.pose.position.x']    # nested fields flattened with dots

Decoding uses mcap-ros2-support's decoder built from the ``ros2msg`` schema
stored in the file, so any type recorded (the project's CpgParameters and
CpgState included) decodes without its package installed.

Flattening rules:

- ``builtin_interfaces/Time`` and ``Duration`` values become float seconds
  (``header.stamp``, ``clock``).
- Numbers and bools: 1-D arrays. Strings: 1-D arrays of str.
- Sequences and fixed arrays of numbers: 2-D arrays ``(N, width)``; rows of
  another length are padded with NaN. When a sibling string sequence names the
  elements (``name``, ``names``, ``*_names``; for CpgState ``sync_errors_rad`` and
  ``edge_offsets_rad`` and CpgParameters ``phase_offsets_rad`` the ``*_leaders``/``*_followers``
  pairs as ``leader->follower``), its names are the columns
  (``Table.columns[field]``) and every row is aligned by name.
- Sequences of messages (``PoseArray.poses``): each leaf as a 2-D array
  (``poses.position.x``, shape ``(N, max count)``), NaN padded; deeper or
  string leaves as object arrays of lists.

Truncated files (a recorder killed with SIGKILL, no summary) are read up to
the last complete record; ``load`` notes it in ``Table.truncated``.

Command line: ``python -m cpg_bringup.recording.reader PATH`` prints a
``ros2 bag info``-like summary; ``--topic T --csv [FILE]`` exports one topic.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Sequence, Tuple

import numpy as np

__all__ = ['Table', 'RawMessage', 'counts', 'iter_raw', 'iter_decoded', 'load', 'info', 'main',
           'mcap_files']

# (type, field) -> (leaders, followers) naming the elements as 'leader->follower'
_PAIR_COLUMNS = {
    ('cpg_interfaces/msg/CpgState', 'sync_errors_rad'): ('edge_leaders', 'edge_followers'),
    ('cpg_interfaces/msg/CpgState', 'edge_offsets_rad'): ('edge_leaders', 'edge_followers'),
    ('cpg_interfaces/msg/CpgParameters', 'phase_offsets_rad'): ('phase_leaders',
                                                                'phase_followers'),
}


@dataclass
class RawMessage:
    topic: str
    type: str
    schema: bytes
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class Table:
    """The messages of one topic as arrays. ``len(table)`` = number of messages N."""

    topic: str
    type: str
    log_time: np.ndarray  # (N,) receive time [s since the epoch]
    t: np.ndarray  # (N,) header.stamp [s] if the type has a header, else log_time
    fields: Dict[str, np.ndarray] = field(default_factory=dict)
    columns: Dict[str, List[str]] = field(default_factory=dict)
    truncated: bool = False

    def __len__(self) -> int:
        return int(self.log_time.shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        if name == 't':
            return self.t
        if name == 'log_time':
            return self.log_time
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f'{self.topic} has no field {name!r}; fields: '
                           f'{", ".join(self.fields)}') from None

    def __contains__(self, name: str) -> bool:
        return name in ('t', 'log_time') or name in self.fields

    def keys(self) -> List[str]:
        return list(self.fields)

    def column(self, name: str, column: str) -> np.ndarray:
        """One named column of a 2-D field, e.g. ``column('position', 'right_flap')``."""
        cols = self.columns.get(name)
        if not cols or column not in cols:
            raise KeyError(f'{self.topic}.{name} has no column {column!r} '
                           f'(columns: {cols})')
        return self.fields[name][:, cols.index(column)]

    def to_csv(self, out) -> None:
        """Write one row per message: t, log_time, then every field (2-D: one per column)."""
        header = ['t', 'log_time']
        series: List[np.ndarray] = [self.t, self.log_time]
        naming = {n for n in self.fields if self.fields[n].dtype == object
                  and any(self.columns.get(f) for f in self.fields if f != n)}
        for name, arr in self.fields.items():
            if name in naming:
                continue  # the names are in the column headers
            if arr.ndim == 2:
                cols = self.columns.get(name) or [str(i) for i in range(arr.shape[1])]
                for i, c in enumerate(cols):
                    header.append(f'{name}[{c}]')
                    series.append(arr[:, i])
            else:
                header.append(name)
                series.append(arr)
        writer = csv.writer(out)
        writer.writerow(header)
        for i in range(len(self)):
            writer.writerow([_csv_value(s[i]) for s in series])


def _csv_value(v):
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (list, tuple)):
        return json.dumps(list(v))
    if isinstance(v, np.generic):
        return v.item()
    return v


# -- files ------------------------------------------------------------------------------
def mcap_files(path) -> List[Path]:
    """The MCAP files of a bag directory (metadata.yaml order, else sorted), or [path]."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f'no recording at {path}: give a bag folder (metadata.yaml and '
                                '*.mcap, such as runs/<run>/recording) or an .mcap file')
    meta = path / 'metadata.yaml'
    files: List[Path] = []
    if meta.is_file():
        try:
            import yaml
            info_ = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
            files = [path / p for p in info_.get('relative_file_paths', [])
                     if (path / p).is_file()]
        except Exception:  # a half-written metadata file: fall back to the listing
            files = []
    if not files:
        files = sorted(path.glob('*.mcap'), key=_split_index)
    if not files:
        hint = (f'the run folder\'s bag is {path / "recording"}' if (path / 'recording').is_dir()
                else 'give a bag folder (metadata.yaml and *.mcap, such as '
                     'runs/<run>/recording) or an .mcap file')
        raise FileNotFoundError(f'no .mcap file in {path}; {hint}')
    return files


def _split_index(p: Path):
    stem = p.stem
    tail = stem.rsplit('_', 1)[-1]
    return (stem.rsplit('_', 1)[0], int(tail)) if tail.isdigit() else (stem, -1)


class _Truncated:
    def __init__(self):
        self.value = False


def _iter_file(path: Path, flag: _Truncated) -> Iterator[RawMessage]:
    """Records of one MCAP file in file order, tolerating a missing summary or a cut end."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    with open(path, 'rb') as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels[record.channel_id]
                    sch = schemas.get(ch.schema_id)
                    yield RawMessage(ch.topic, sch.name if sch else '', sch.data if sch else b'',
                                     record.log_time, record.publish_time, record.data)
        except Exception as exc:  # truncated record or chunk (crash): keep what was read
            if isinstance(exc, (KeyboardInterrupt, GeneratorExit)):
                raise
            flag.value = True


def iter_raw(path, topics: Optional[Iterable[str]] = None,
             truncated: Optional[_Truncated] = None) -> Iterator[RawMessage]:
    """Serialized messages of a recording, file after file, in file order."""
    wanted = set(topics) if topics is not None else None
    flag = truncated if truncated is not None else _Truncated()
    for f in mcap_files(path):
        for m in _iter_file(f, flag):
            if wanted is None or m.topic in wanted:
                yield m


def iter_decoded(path, topics: Optional[Iterable[str]] = None,
                 truncated: Optional[_Truncated] = None):
    """``(RawMessage, decoded message)`` pairs, decoded with mcap-ros2-support."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    factory = DecoderFactory()
    decoders = {}
    for m in iter_raw(path, topics, truncated):
        dec = decoders.get(m.type)
        if dec is None:
            # the factory caches by schema id: one id per type here (files may differ)
            dec = factory.decoder_for('cdr', Schema(id=len(decoders) + 1, name=m.type,
                                                    encoding='ros2msg', data=m.schema))
            decoders[m.type] = dec
        yield m, dec(m.data)


# -- flattening -------------------------------------------------------------------------
def _slots(obj) -> Optional[Sequence[str]]:
    slots = getattr(type(obj), '__slots__', None)
    if slots is None or isinstance(obj, (str, bytes)):
        return None
    return [s for s in slots if not s.startswith('_')]


def _is_time(obj, slots) -> bool:
    return list(slots) == ['sec', 'nanosec']


def _flatten(obj, prefix: str, out: dict) -> None:
    slots = _slots(obj)
    if slots is not None:
        if _is_time(obj, slots):
            out[prefix] = obj.sec + obj.nanosec * 1e-9
            return
        for s in slots:
            _flatten(getattr(obj, s), f'{prefix}.{s}' if prefix else s, out)
        return
    if isinstance(obj, (bytes, bytearray)):
        out[prefix] = list(obj)
        return
    if isinstance(obj, (list, tuple)) or hasattr(obj, 'tolist'):
        seq = obj.tolist() if hasattr(obj, 'tolist') else obj
        if seq and _slots(seq[0]) is not None:
            # a sequence of messages: each leaf as a list over the elements
            parts = []
            for el in seq:
                d = {}
                _flatten(el, '', d)
                parts.append(d)
            for key in parts[0]:
                out[f'{prefix}.{key}'] = _SeqOfMsg([p.get(key) for p in parts])
            return
        out[prefix] = list(seq)
        return
    out[prefix] = obj


class _SeqOfMsg(list):
    """Marks a list that came from a sequence of messages (no naming of columns)."""


def _names_for(type_name: str, fname: str, flat_keys: Sequence[str]):
    """The sibling key(s) naming the elements of sequence field ``fname``, or None."""
    parent, _, leaf = fname.rpartition('.')
    pair = _PAIR_COLUMNS.get((type_name, fname))
    if pair is not None:
        return pair
    pre = parent + '.' if parent else ''
    candidates = [k for k in flat_keys
                  if k.startswith(pre) and '.' not in k[len(pre):]
                  and (k[len(pre):] in ('name', 'names') or k[len(pre):].endswith('_names'))
                  and k != fname]
    if len(candidates) == 1:
        return (candidates[0],)
    joint = [c for c in candidates if c.endswith('joint_names')]
    return (joint[0],) if len(joint) == 1 else None


def _build_table(topic: str, type_name: str, rows: List[dict], log_ns: List[int]) -> Table:
    log_time = np.asarray(log_ns, dtype=np.int64) * 1e-9
    keys: List[str] = []
    seen = set()
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                keys.append(k)
    fields: Dict[str, np.ndarray] = {}
    columns: Dict[str, List[str]] = {}
    string_seqs = set()
    for k in keys:
        vals = [r.get(k) for r in rows]
        sample = next((v for v in vals if v is not None), None)
        if isinstance(sample, list) and not isinstance(sample, _SeqOfMsg):
            if any(isinstance(x, str) for v in vals if v for x in v):
                string_seqs.add(k)
    for k in keys:
        vals = [r.get(k) for r in rows]
        sample = next((v for v in vals if v is not None), None)
        if isinstance(sample, list):
            if k in string_seqs or isinstance(sample, _SeqOfMsg) and _has_nonnumeric(vals):
                arr = np.empty(len(vals), dtype=object)
                arr[:] = [list(v) if v is not None else [] for v in vals]
                fields[k] = arr
                continue
            names_key = None if isinstance(sample, _SeqOfMsg) else _names_for(
                type_name, k, keys)
            if names_key is not None and all(n in string_seqs for n in names_key):
                arr, cols = _aligned(vals, rows, names_key)
                if arr is not None:
                    fields[k], columns[k] = arr, cols
                    continue
            fields[k] = _padded(vals)
        elif isinstance(sample, str):
            fields[k] = np.array(['' if v is None else v for v in vals], dtype=str)
        elif isinstance(sample, bool):
            fields[k] = np.array([bool(v) for v in vals], dtype=bool)
        elif isinstance(sample, int) and all(isinstance(v, int) for v in vals):
            fields[k] = np.array(vals, dtype=np.int64)
        else:
            fields[k] = np.array([np.nan if v is None else v for v in vals], dtype=np.float64)
    if 'header.stamp' in fields:
        t = fields['header.stamp']
    else:
        t = log_time
    return Table(topic, type_name, log_time, np.asarray(t, dtype=np.float64), fields, columns)


def _has_nonnumeric(vals) -> bool:
    for v in vals:
        for x in v or ():
            if not isinstance(x, (int, float, bool)) or isinstance(x, list):
                return True
    return False


def _padded(vals: List[Optional[list]]) -> np.ndarray:
    width = max((len(v) for v in vals if v is not None), default=0)
    arr = np.full((len(vals), width), np.nan)
    for i, v in enumerate(vals):
        if v:
            arr[i, :len(v)] = [np.nan if x is None else x for x in v]
    return arr


def _aligned(vals, rows, names_key) -> Tuple[Optional[np.ndarray], List[str]]:
    def names_of(r):
        lists = [r.get(n) or [] for n in names_key]
        if len(lists) == 1:
            return list(lists[0])
        return [f'{a}->{b}' for a, b in zip(*lists)]

    per_row = [names_of(r) for r in rows]
    cols: List[str] = []
    index: Dict[str, int] = {}
    for v, names in zip(vals, per_row):
        if v and len(names) == len(v):
            for n in names:
                if n not in index:
                    index[n] = len(cols)
                    cols.append(n)
    if not cols:
        return None, []
    arr = np.full((len(vals), len(cols)), np.nan)
    for i, (v, names) in enumerate(zip(vals, per_row)):
        if not v:
            continue
        if len(names) != len(v):  # elements without names: keep them in order
            arr[i, :min(len(v), len(cols))] = v[:len(cols)]
            continue
        for n, x in zip(names, v):
            arr[i, index[n]] = x
    return arr, cols


# -- API --------------------------------------------------------------------------------
CACHE_VERSION = 1


CACHE_KEEP = 16      # decoded recordings kept in the cache folder (the newest)


def cache_dir() -> Path:
    """Where decoded recordings are cached: `$CPG_CACHE_DIR`, else
    `$XDG_CACHE_HOME/cpg_flight/recordings` (`~/.cache/...`). Never inside a recording."""
    if os.environ.get('CPG_CACHE_DIR'):
        return Path(os.environ['CPG_CACHE_DIR'])
    base = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(base) / 'cpg_flight' / 'recordings'


def _cache_path(path: Path) -> Path:
    import hashlib
    name = hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:20]
    return cache_dir() / f'{name}.pkl.zst'


def _prune_cache(folder: Path, keep: int = CACHE_KEEP) -> None:
    entries = sorted(folder.glob('*.pkl.zst'), key=lambda f: f.stat().st_mtime, reverse=True)
    for old in entries[keep:]:
        old.unlink(missing_ok=True)


def _cache_key(path: Path):
    return [CACHE_VERSION] + [(f.name, f.stat().st_size, f.stat().st_mtime_ns)
                              for f in mcap_files(path)]


def load(path, topics: Optional[Iterable[str]] = None, cache: bool = True
         ) -> Dict[str, Table]:
    """Load a recording into one Table per topic (see the module docstring for the rules).

    :param path: a bag directory (``metadata.yaml`` + ``*_N.mcap``) or one ``.mcap`` file.
    :param topics: topics to load (default: all).
    :param cache: keep the decoded tables of the whole recording in the cache folder
        (`cache_dir()`, one file per recording path, the newest CACHE_KEEP kept; nothing
        is written into the recording), valid while the MCAP files keep their size and
        modification time; a later ``load`` of the same recording then takes a
        fraction of a second. Decoding is about 60 us per message.
    """
    path = Path(path)
    wanted = list(topics) if topics is not None else None
    if cache:
        import pickle
        cpath = _cache_path(path)
        key = _cache_key(path)
        try:
            import zstandard
            with open(cpath, 'rb') as f:
                stored_key, tables = pickle.loads(
                    zstandard.ZstdDecompressor().decompress(f.read()))
            if stored_key == key:
                return tables if wanted is None else {
                    t: tables[t] for t in wanted if t in tables}
        except Exception:  # absent, stale or unreadable: decode again
            pass
        if wanted is None:
            tables = _load(path, None)
            try:
                cpath.parent.mkdir(parents=True, exist_ok=True)
                tmp = cpath.with_name(cpath.name + f'.{os.getpid()}.tmp')
                import zstandard
                blob = pickle.dumps((key, tables), protocol=pickle.HIGHEST_PROTOCOL)
                tmp.write_bytes(zstandard.ZstdCompressor(level=3).compress(blob))
                os.replace(tmp, cpath)
                _prune_cache(cpath.parent)
            except OSError:  # no writable cache folder: no cache, no harm
                pass
            return tables
    return _load(path, wanted)


def _load(path: Path, topics) -> Dict[str, Table]:
    flag = _Truncated()
    rows: Dict[str, List[dict]] = {}
    logs: Dict[str, List[int]] = {}
    types: Dict[str, str] = {}
    for raw, msg in iter_decoded(path, topics, flag):
        flat: dict = {}
        _flatten(msg, '', flat)
        rows.setdefault(raw.topic, []).append(flat)
        logs.setdefault(raw.topic, []).append(raw.log_time_ns)
        types[raw.topic] = raw.type
    tables = {}
    for topic in sorted(rows):
        table = _build_table(topic, types[topic], rows[topic], logs[topic])
        table.truncated = flag.value
        tables[topic] = table
    return tables


def counts(path) -> Dict[str, int]:
    """Messages per topic of a recording.

    From the recorder's ``counts.json`` when it says the bag was closed
    (``complete``), else by counting the messages in the file(s) (a killed bag).
    """
    path = Path(path)
    sidecar = path / 'counts.json'
    if sidecar.is_file():
        try:
            data = json.loads(sidecar.read_text())
            if data.get('complete'):
                return {t: int(d['count']) for t, d in data['topics'].items()}
        except (ValueError, KeyError, TypeError):
            pass
    return {t: d['count'] for t, d in info(path)['topics'].items()}


def info(path) -> dict:
    """Per-topic type, count and time span, from the messages themselves (no decoding)."""
    flag = _Truncated()
    topics: Dict[str, dict] = {}
    total = 0
    t0 = t1 = None
    files = [str(f) for f in mcap_files(path)]
    for m in iter_raw(path, truncated=flag):
        d = topics.setdefault(m.topic, {'type': m.type, 'count': 0, 'bytes': 0,
                                        'first_log_ns': m.log_time_ns,
                                        'last_log_ns': m.log_time_ns})
        d['count'] += 1
        d['bytes'] += len(m.data)
        d['first_log_ns'] = min(d['first_log_ns'], m.log_time_ns)
        d['last_log_ns'] = max(d['last_log_ns'], m.log_time_ns)
        total += 1
        t0 = m.log_time_ns if t0 is None else min(t0, m.log_time_ns)
        t1 = m.log_time_ns if t1 is None else max(t1, m.log_time_ns)
    return {'files': files, 'message_count': total, 'truncated': flag.value,
            'start_ns': t0, 'end_ns': t1, 'topics': dict(sorted(topics.items()))}


def _format_info(d: dict) -> str:
    lines = []
    size = sum(Path(f).stat().st_size for f in d['files'])
    dur = ((d['end_ns'] - d['start_ns']) * 1e-9) if d['start_ns'] is not None else 0.0
    lines.append(f'Files:             {", ".join(d["files"])}')
    lines.append(f'Bag size:          {size / 1e6:.3f} MB')
    lines.append('Storage id:        mcap')
    lines.append(f'Duration:          {dur:.3f} s')
    if d['start_ns'] is not None:
        lines.append(f'Start:             {d["start_ns"] * 1e-9:.6f} (log time, s)')
        lines.append(f'End:               {d["end_ns"] * 1e-9:.6f}')
    lines.append(f'Messages:          {d["message_count"]}')
    if d['truncated']:
        lines.append('Note:              file(s) end in an incomplete record or chunk '
                     '(recorder killed?); complete chunks were read')
    lines.append('Topic information:')
    width = max((len(t) for t in d['topics']), default=5)
    for topic, t in d['topics'].items():
        span = (t['last_log_ns'] - t['first_log_ns']) * 1e-9
        rate = (t['count'] - 1) / span if span > 0 else math.nan
        lines.append(f'  {topic:<{width}}  {t["type"]:<36} count {t["count"]:>8}  '
                     f'span {span:9.3f} s  rate {rate:9.1f} Hz')
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(
        prog='python -m cpg_bringup.recording.reader',
        description='Summarize a recording (bag directory or .mcap), or export a topic as CSV.')
    ap.add_argument('path', help='bag directory or .mcap file')
    ap.add_argument('--topic', help='topic to show or export')
    ap.add_argument('--csv', nargs='?', const='-', metavar='FILE',
                    help='with --topic: write the topic as CSV to FILE (default stdout)')
    ap.add_argument('--json', action='store_true', help='print the summary as JSON')
    opts = ap.parse_args(argv)
    try:
        if opts.csv is not None:
            if not opts.topic:
                ap.error('--csv needs --topic')
            tables = load(opts.path, topics=[opts.topic])
            if opts.topic not in tables:
                have = ', '.join(info(opts.path)['topics'])
                print(f'reader: error: no messages on {opts.topic} in {opts.path} '
                      f'(topics: {have})', file=sys.stderr)
                return 2
            if opts.csv == '-':
                tables[opts.topic].to_csv(sys.stdout)
            else:
                with open(opts.csv, 'w', newline='') as f:
                    tables[opts.topic].to_csv(f)
                print(f'wrote {len(tables[opts.topic])} rows to {opts.csv}')
            return 0
        d = info(opts.path)
        if opts.topic:
            tables = load(opts.path, topics=[opts.topic])
            if opts.topic not in tables:
                print(f'reader: error: no messages on {opts.topic}', file=sys.stderr)
                return 2
            tab = tables[opts.topic]
            print(f'{opts.topic} [{tab.type}] {len(tab)} messages, '
                  f't {tab.t[0]:.6f} .. {tab.t[-1]:.6f} s')
            for name, arr in tab.fields.items():
                cols = f' columns {tab.columns[name]}' if name in tab.columns else ''
                print(f'  {name:<40} {str(arr.dtype):<8} {arr.shape}{cols}')
            return 0
        if opts.json:
            print(json.dumps(d, indent=2))
        else:
            print(_format_info(d))
        return 0
    except FileNotFoundError as exc:
        print(f'reader: error: {exc}', file=sys.stderr)
        return 2
    except BrokenPipeError:  # `| head`
        sys.stdout = open(os.devnull, 'w')
        return 0


if __name__ == '__main__':
    sys.exit(main())
