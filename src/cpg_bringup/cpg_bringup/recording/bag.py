"""A rosbag2-layout bag directory of MCAP files, written from serialized (CDR) messages.

Layout, as rosbag2 makes it::

    <bag_dir>/<name>_0.mcap     name = basename of bag_dir; _1, _2 ... after splits
    <bag_dir>/metadata.yaml     rosbag2_bagfile_information, version 9 (Jazzy)
    <bag_dir>/counts.json       this project's sidecar: messages per topic, files, complete flag

Each MCAP file: profile ``ros2``, one ``ros2msg`` schema per type (full nested
definition), one ``cdr`` channel per topic with metadata ``offered_qos_profiles``
and ``topic_type_hash``, zstd-compressed chunks. A chunk is closed and handed
to the operating system once it holds ``chunk_size`` bytes or is
``chunk_interval_s`` old, so a process killed with SIGKILL loses at most the
chunk in progress; every earlier chunk reads back with a non-seeking MCAP
reader. ``close()`` writes the summary and indexes (valid, seekable file) and
the final ``metadata.yaml`` and ``counts.json``.

No rclpy import here.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import yaml
from mcap.writer import CompressionType, Writer

from cpg_bringup.recording import msgdefs
from cpg_bringup.recording.qos import offered_profiles_yaml

LIBRARY = 'cpg_bringup recorder (mcap python writer)'
_RECORD_OVERHEAD = 40  # MCAP Message record: opcode, length, channel, sequence, two times


@dataclass
class TopicInfo:
    name: str
    type: str
    offered: List[dict]
    type_hash: str = ''
    count: int = 0
    first_log_ns: Optional[int] = None
    last_log_ns: Optional[int] = None


@dataclass
class _FileInfo:
    path: str
    count: int = 0
    start_ns: Optional[int] = None
    end_ns: Optional[int] = None


@dataclass
class _OpenFile:
    stream: object
    writer: Writer
    channels: Dict[str, int] = field(default_factory=dict)
    schemas: Dict[str, int] = field(default_factory=dict)
    size: int = 0


class BagWriter:
    """Write serialized messages into a rosbag2-layout bag directory of MCAP files.

    :param bag_dir: directory to create (it must not exist or be empty).
    :param chunk_size: uncompressed bytes per chunk (bounds what SIGKILL can lose).
    :param chunk_interval_s: a chunk older than this (wall clock) is closed on the next write
        or ``poll()``; 0 disables.
    :param compression: ``zstd``, ``lz4`` or ``none`` (chunk compression, inside the MCAP).
    :param max_bag_size: split to a new file past this many bytes (0: no split by size).
    :param max_bag_duration_s: split to a new file past this span of log time (0: none).
    """

    def __init__(self, bag_dir, *, chunk_size: int = 1 << 20, chunk_interval_s: float = 1.0,
                 compression: str = 'zstd', max_bag_size: int = 0,
                 max_bag_duration_s: float = 0.0):
        comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE, '': CompressionType.NONE}
        if compression not in comp:
            raise ValueError(f'compression {compression!r}: accepted are zstd, lz4, none')
        if chunk_size < 1024:
            raise ValueError(f'chunk_size {chunk_size}: must be at least 1024 bytes')
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and any(self.bag_dir.iterdir()):
            raise FileExistsError(
                f'bag directory {self.bag_dir} exists and is not empty: choose another output')
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.name = self.bag_dir.name
        self._compression = comp[compression]
        self._chunk_size = int(chunk_size)
        self._chunk_interval_s = float(chunk_interval_s)
        self._max_bag_size = int(max_bag_size)
        self._max_bag_duration_ns = int(max_bag_duration_s * 1e9)
        self.topics: Dict[str, TopicInfo] = {}
        self.files: List[_FileInfo] = []
        self._file: Optional[_OpenFile] = None
        self._pending = 0
        self._chunk_opened = None
        self._sequence: Dict[str, int] = {}
        self.closed = False
        self._open_next_file()
        self.write_status(complete=False)

    # -- files ---------------------------------------------------------------------------
    def _open_next_file(self):
        index = len(self.files)
        rel = f'{self.name}_{index}.mcap'
        stream = open(self.bag_dir / rel, 'wb')
        writer = Writer(stream, chunk_size=self._chunk_size * 4, compression=self._compression)
        writer.start(profile='ros2', library=LIBRARY)
        self._file = _OpenFile(stream=stream, writer=writer)
        self.files.append(_FileInfo(path=rel))
        for info in self.topics.values():  # a split file holds every channel known so far
            self._register(info)
        self._file.writer.flush()  # header, schemas and channels reach the OS at once
        self._file.stream.flush()

    def _close_file(self):
        if self._file is None:
            return
        self._file.writer.finish()
        self._file.stream.flush()
        os.fsync(self._file.stream.fileno())
        self._file.stream.close()
        self._file = None

    def _register(self, info: TopicInfo):
        f = self._file
        if info.type not in f.schemas:
            f.schemas[info.type] = f.writer.register_schema(
                name=info.type, encoding='ros2msg',
                data=msgdefs.full_definition(info.type).encode())
        f.channels[info.name] = f.writer.register_channel(
            topic=info.name, message_encoding='cdr', schema_id=f.schemas[info.type],
            metadata={'offered_qos_profiles': offered_profiles_yaml(info.offered),
                      'topic_type_hash': info.type_hash})

    # -- public --------------------------------------------------------------------------
    def add_topic(self, topic: str, type_name: str, offered: List[dict],
                  type_hash: str = '') -> None:
        """Declare a topic (its schema text must be found, else DefinitionNotFound).

        Its MCAP channel is written with the first message (or at the next split), so
        ``set_offered`` may still change the QoS profiles stored with it until then.
        """
        if topic in self.topics:
            return
        type_name = msgdefs.normalize_type(type_name)
        msgdefs.full_definition(type_name)  # raise now if the definition is missing
        info = TopicInfo(topic, type_name, list(offered),
                         type_hash or msgdefs.type_hash(type_name))
        self.topics[topic] = info
        self._sequence[topic] = 0

    def set_offered(self, topic: str, offered: List[dict]) -> None:
        """The publishers' QoS profiles of ``topic`` (metadata.yaml; channels not yet written)."""
        self.topics[topic].offered = list(offered)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialized message of a declared topic."""
        info = self.topics[topic]
        fi = self.files[-1]
        if fi.count and (
                (self._max_bag_size and self._file.size >= self._max_bag_size)
                or (self._max_bag_duration_ns
                    and log_time_ns - fi.start_ns >= self._max_bag_duration_ns)):
            self.split()
            fi = self.files[-1]
        if topic not in self._file.channels:
            self._register(info)
        seq = self._sequence[topic] = self._sequence[topic] + 1
        self._file.writer.add_message(self._file.channels[topic], log_time=log_time_ns,
                                      data=data, publish_time=publish_time_ns,
                                      sequence=seq & 0xFFFFFFFF)
        n = len(data) + _RECORD_OVERHEAD
        self._pending += n
        self._file.size += n
        info.count += 1
        fi.count += 1
        if info.first_log_ns is None:
            info.first_log_ns = log_time_ns
        info.last_log_ns = log_time_ns
        fi.start_ns = log_time_ns if fi.start_ns is None else min(fi.start_ns, log_time_ns)
        fi.end_ns = log_time_ns if fi.end_ns is None else max(fi.end_ns, log_time_ns)
        if self._chunk_opened is None:
            self._chunk_opened = time.monotonic()
        if self._pending >= self._chunk_size:
            self.flush_chunk()

    def poll(self) -> None:
        """Close the chunk in progress if it is older than ``chunk_interval_s``."""
        if (self._chunk_interval_s > 0 and self._chunk_opened is not None
                and time.monotonic() - self._chunk_opened >= self._chunk_interval_s):
            self.flush_chunk()

    def flush_chunk(self) -> None:
        """Close the chunk in progress and hand it to the OS (survives SIGKILL of this process)."""
        if self._file is None:
            return
        self._file.writer.flush()
        self._pending = 0
        self._chunk_opened = None

    def split(self) -> None:
        """Finish the current file and continue in the next ``<name>_<i>.mcap``."""
        self._close_file()
        self._pending = 0
        self._chunk_opened = None
        self._open_next_file()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def counts(self) -> Dict[str, int]:
        return {name: t.count for name, t in sorted(self.topics.items())}

    def close(self) -> None:
        """Finish the file (summary, indexes), then write metadata.yaml and counts.json."""
        if self.closed:
            return
        self._close_file()
        self.closed = True
        self.write_status(complete=True)

    # -- metadata ------------------------------------------------------------------------
    def metadata(self) -> dict:
        starts = [f.start_ns for f in self.files if f.start_ns is not None]
        ends = [f.end_ns for f in self.files if f.end_ns is not None]
        start = min(starts) if starts else 0
        end = max(ends) if ends else start
        return {'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': end - start},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self.message_count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.offered,
                                    'type_description_hash': t.type_hash},
                 'message_count': t.count}
                for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [f.path for f in self.files],
            'files': [{'path': f.path,
                       'starting_time': {'nanoseconds_since_epoch': f.start_ns or 0},
                       'duration': {'nanoseconds': (f.end_ns or 0) - (f.start_ns or 0)},
                       'message_count': f.count} for f in self.files],
            'custom_data': {'recorded_by': 'cpg_bringup recorder_node'},
            'ros_distro': 'jazzy',
        }}

    def write_status(self, complete: bool) -> None:
        """Write metadata.yaml and counts.json atomically (also while recording)."""
        meta = self.metadata()
        info = meta['rosbag2_bagfile_information']
        counts = {
            'complete': complete,
            'bag_dir': str(self.bag_dir),
            'files': info['relative_file_paths'],
            'message_count': info['message_count'],
            'duration_s': info['duration']['nanoseconds'] * 1e-9,
            'topics': {t.name: {'type': t.type, 'count': t.count,
                                'first_log_time_ns': t.first_log_ns,
                                'last_log_time_ns': t.last_log_ns}
                       for t in sorted(self.topics.values(), key=lambda t: t.name)},
        }
        _atomic_write(self.bag_dir / 'metadata.yaml',
                      yaml.safe_dump(meta, default_flow_style=False, sort_keys=False))
        _atomic_write(self.bag_dir / 'counts.json', json.dumps(counts, indent=2) + '\n')


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(text)
    os.replace(tmp, path)
