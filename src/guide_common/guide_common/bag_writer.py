"""Write session bags with rosbags: one connection per session topic, closed cleanly on faults.

Crash safety (a recorder killed by SIGKILL, OOM or power loss). rosbags' MCAP
writer keeps the open chunk in memory and writes it out only when it passes
1 MiB (a fixed size, no knob) or at close; the summary, the footer and
metadata.yaml are written only at close, and nothing is flushed or fsynced. A
killed writer so leaves an MCAP without its footer, with up to a chunk (1 MiB)
of data never written, in a folder with no metadata.yaml, which rosbags' Reader
refuses (its sqlite3 writer commits only at close: a kill loses everything).
With a FlushPolicy the writer:

- writes the MCAP header and metadata.yaml at open, so the folder is a bag from
  the first second, and metadata.yaml again at every flush, with the counts then
  on disk;
- at every message on one of policy.topics (the /episode START, STOP and
  ABORT events), and once the oldest unwritten message is policy.period_s old,
  closes the open chunk, flushes it to the file and fsyncs it (sqlite3: commits,
  with cache_spill off so that the file holds only committed pages between
  commits: rosbags reads it as immutable, ignoring a hot journal).

What a kill loses is the data after the last flush: at most the episode in
progress, and of it at most its last period_s + the gap to the next write or
flush_if_due call (the bag recorder calls it every 0.5 s: at most 1.5 s). Every
episode whose STOP was written is whole on disk, because the STOP itself is
flushed before the next message is taken. guide_common.dataset reads such a bag
back (bag_recovery streams the MCAP without its summary).
"""

from dataclasses import dataclass
import math
import os
import pathlib

from rosbags.rosbag2 import StoragePlugin, Writer
import yaml

from guide_common import bag_layout

STORAGE = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


@dataclass(frozen=True)
class FlushPolicy:
    """When the writer puts what it holds in memory on disk (see the module docstring)."""

    period_s: float = 1.0
    """Longest a written message waits in memory, s of log time."""
    topics: tuple = (bag_layout.EPISODE,)
    """A message on one of these is on disk before the next one is taken."""
    fsync: bool = True
    """fsync at each flush (survives power loss, not only a killed process)."""

    def __post_init__(self):
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise ValueError(f'period_s must be finite and > 0, not {self.period_s}')


RECORDER_FLUSH = FlushPolicy()
"""The bag recorder's: every episode event, and at most 1 s of data in memory."""


def flush_due(policy: FlushPolicy, topic, oldest_unflushed_ns, now_ns) -> bool:
    """Whether a flush is due after a message on topic (None: a timer tick) at now_ns.

    oldest_unflushed_ns: log time of the first message not yet on disk, None when all are.
    """
    if oldest_unflushed_ns is None:
        return False
    return topic in policy.topics or now_ns - oldest_unflushed_ns >= policy.period_s * 1e9


def _metadata_yaml(writer: Writer, storage_file: pathlib.Path) -> str:
    """rosbag2 metadata.yaml of what writer has written so far, as Writer.close writes it."""
    count = sum(writer.counts.values())
    start_ns = writer.min_timestamp if count else 0
    duration_ns = max(0, writer.max_timestamp - writer.min_timestamp) if count else 0
    info = {
        'version': writer.version,
        'storage_identifier': writer.storage_plugin.name.lower(),
        'relative_file_paths': [storage_file.name],
        'duration': {'nanoseconds': duration_ns},
        'starting_time': {'nanoseconds_since_epoch': start_ns},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                'serialization_format': c.ext.serialization_format,
                                'offered_qos_profiles': [],
                                'type_description_hash': c.digest},
             'message_count': writer.counts[c.id]}
            for c in writer.connections],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': storage_file.name,
                   'starting_time': {'nanoseconds_since_epoch': start_ns},
                   'duration': {'nanoseconds': duration_ns}, 'message_count': count}],
        'custom_data': None,
        'ros_distro': 'rosbags',
    }
    return yaml.safe_dump({'rosbag2_bagfile_information': info}, default_flow_style=False)


def _write_atomically(path: pathlib.Path, text: str):
    tmp = path.with_suffix(path.suffix + '.tmp')
    tmp.write_text(text, 'utf8')
    tmp.replace(path)


def _flush_storage(storage, fsync: bool):
    """Put everything the storage plugin holds on disk (rosbags 0.11's McapWriter, Sqlite3Writer).

    MCAP: close the open chunk if it holds a message (an empty one would carry bogus
    times), then flush Python's buffer and fsync. sqlite3: commit the transaction.
    """
    if hasattr(storage, 'conn'):
        storage.conn.commit()
        return
    if storage.chunk.msgs:
        storage.close_chunk()
    storage.bio.flush()
    if fsync:
        os.fsync(storage.bio.fileno())


class SessionWriter:
    """A rosbag2 bag holding the session topics; use as a context manager.

    flush: a FlushPolicy makes the bag crash-safe (the module docstring); None writes
    as rosbags does (the offline collector's bags, which a rerun makes again).
    """

    def __init__(self, path, storage: str = 'mcap', topics=None,
                 flush: FlushPolicy | None = None):
        if storage not in STORAGE:
            raise ValueError(f'storage must be one of {sorted(STORAGE)}, not {storage!r}')
        self.path = pathlib.Path(path)
        self.storage = storage
        self.topics = dict(topics or bag_layout.TOPICS)
        self.flush_policy = flush
        self._writer = None
        self._connections = {}
        self._oldest_unflushed_ns = None
        self.messages = 0
        self.bytes = 0
        self.flushed_messages = 0
        """Messages on disk at the last flush (with a flush policy)."""

    def open(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        store = bag_layout.typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGE[self.storage])
        self._writer.open()
        for topic, msgtype in self.topics.items():
            self._connections[topic] = self._writer.add_connection(topic, msgtype,
                                                                   typestore=store)
        if self.flush_policy is not None:
            if self.storage == 'sqlite3':  # no uncommitted page in the file between commits
                self._writer.storage.conn.execute('PRAGMA cache_spill = OFF')
            _flush_storage(self._writer.storage, self.flush_policy.fsync)
            self._write_metadata()
        return self

    def write(self, topic: str, stamp_ns: int, data):
        """Write one CDR-serialised message at log time stamp_ns."""
        self._writer.write(self._connections[topic], int(stamp_ns), bytes(data))
        self.messages += 1
        self.bytes += len(data)
        if self.flush_policy is None:
            return
        if self._oldest_unflushed_ns is None:
            self._oldest_unflushed_ns = int(stamp_ns)
        if flush_due(self.flush_policy, topic, self._oldest_unflushed_ns, int(stamp_ns)):
            self.flush()

    def flush_if_due(self, now_ns: int):
        """Flush when the oldest message in memory is period_s old (for a timer)."""
        if self.flush_policy is not None and self._writer is not None and \
                flush_due(self.flush_policy, None, self._oldest_unflushed_ns, int(now_ns)):
            self.flush()

    def flush(self):
        """Put every message written so far on disk, and metadata.yaml with their counts."""
        if self._writer is None or self._oldest_unflushed_ns is None:
            return
        _flush_storage(self._writer.storage, self.flush_policy is None or
                       self.flush_policy.fsync)
        self._oldest_unflushed_ns = None
        self.flushed_messages = self.messages
        self._write_metadata()

    def _write_metadata(self):
        _write_atomically(self._writer.metapath,
                          _metadata_yaml(self._writer, self._writer.storage.path))

    def close(self):
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()
            self.flushed_messages = self.messages
            self._oldest_unflushed_ns = None

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()
