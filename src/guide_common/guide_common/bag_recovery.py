"""Read back a bag whose recorder was killed: an MCAP without its summary, streamed.

rosbags' Reader cannot: it needs metadata.yaml, and it seeks to the MCAP footer
and summary, which a killed writer never wrote ('File end magic is invalid').
This streams the MCAP from its start with the mcap library's StreamReader (no
seeking, chunk by chunk, so memory stays at one chunk) and stops at the first
record the file does not hold whole: every message before it is returned,
nothing after it. It is `mcap recover` without the copy, read in place.

Messages come in file order, which is log-time order for a recorder's bag (one
writer, receive-time stamps); rosbags' Reader merges chunks by log time instead.
"""

from collections import namedtuple
from dataclasses import dataclass
import pathlib
import struct

from mcap.exceptions import McapError, RecordLengthLimitExceeded
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader
import yaml

MCAP_MAGIC = b'\x89MCAP0\r\n'

RecoveredConnection = namedtuple('RecoveredConnection', 'id topic msgtype')
"""What guide_common.dataset takes of a rosbags Connection."""


class _Cut(Exception):
    """The file ends inside a read."""


class _WholeReads:
    """A binary file whose read(n) returns n bytes or raises _Cut; counts what was read."""

    def __init__(self, handle):
        self.handle = handle
        self.offset = 0

    def read(self, size=-1):
        data = self.handle.read(size)
        if size is not None and size >= 0 and len(data) < size:
            raise _Cut()
        self.offset += len(data)
        return data


def storage_file(bag) -> pathlib.Path | None:
    """Return a bag folder's .mcap: the one metadata.yaml names, else the folder's only one.

    None when metadata.yaml cannot be read or names something else: a bag to refuse,
    not to recover.
    """
    bag = pathlib.Path(bag)
    meta = bag / 'metadata.yaml'
    if not meta.exists():
        found = sorted(bag.glob('*.mcap')) if bag.is_dir() else []
        return found[0] if len(found) == 1 else None
    try:
        names = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information'][
            'relative_file_paths']
    except Exception:  # not a metadata.yaml rosbag2 writes
        return None
    if isinstance(names, list) and len(names) == 1 and str(names[0]).endswith('.mcap'):
        return bag / pathlib.PurePath(names[0]).name
    return None


def recoverable_mcap(bag) -> pathlib.Path | None:
    """Return the bag's MCAP when the recovery read is for it, else None.

    That is an MCAP (its magic first, or a part of it) that ends without its footer, or
    whose folder has no metadata.yaml: what a killed writer leaves.
    """
    path = storage_file(bag)
    if path is None or not path.is_file():
        return None
    with path.open('rb') as handle:
        if not MCAP_MAGIC.startswith(handle.read(len(MCAP_MAGIC))):
            return None  # an empty file or a cut magic is a writer killed at once
        size = handle.seek(0, 2)
        handle.seek(max(0, size - len(MCAP_MAGIC)))
        footed = size >= 2 * len(MCAP_MAGIC) and handle.read() == MCAP_MAGIC
    return None if footed and (path.parent / 'metadata.yaml').exists() else path


@dataclass
class Recovery:
    """Stream the messages of an MCAP that may end anywhere; say where and why it ended."""

    path: pathlib.Path
    messages: int = 0
    """Messages read whole."""
    whole_bytes: int = 0
    """Bytes up to the end of the last whole record."""
    size_bytes: int = 0
    last_ns: int | None = None
    """Log time of the last message read."""
    complete: bool = False
    """The file ends with its footer (nothing was lost)."""
    end: str = ''
    """Why reading stopped, after messages() is exhausted."""

    def records(self, topics=None):
        """Yield (RecoveredConnection, log time ns, CDR bytes) of each whole message, in order.

        topics: the topics to yield (None: all). Never raises for a cut or corrupt tail:
        it ends, with the reason in self.end.
        """
        schemas, channels = {}, {}
        with pathlib.Path(self.path).open('rb') as handle:
            self.size_bytes = handle.seek(0, 2)
            handle.seek(0)
            source = _WholeReads(handle)
            reader = StreamReader(source, record_size_limit=self.size_bytes)
            try:
                for record in reader.records:
                    self.whole_bytes = source.offset
                    if isinstance(record, Schema):
                        schemas[record.id] = record.name
                    elif isinstance(record, Channel):
                        channels[record.id] = RecoveredConnection(
                            record.id, record.topic, schemas.get(record.schema_id, ''))
                    elif isinstance(record, Message):
                        conn = channels.get(record.channel_id)
                        if conn is None:
                            raise McapError(f'a message on channel {record.channel_id}, '
                                            'which no channel record defines')
                        self.messages += 1
                        self.last_ns = record.log_time
                        if topics is None or conn.topic in topics:
                            yield conn, record.log_time, record.data
                    elif isinstance(record, Footer):
                        self.complete = True
                self.end = 'the MCAP is complete'
            except (_Cut, RecordLengthLimitExceeded):  # a record longer than the file: cut
                self.end = self._cut_text()
            except (McapError, ValueError, struct.error) as err:
                self.end = (f'unreadable record after byte {self.whole_bytes} '
                            f'({type(err).__name__}: {err})')

    def _cut_text(self):
        lost = self.size_bytes - self.whole_bytes
        where = f'after {self.messages} whole messages, byte {self.whole_bytes}'
        if lost == 0:
            return f'the MCAP ends without its summary {where}'
        return f'the MCAP ends without its summary, inside a record {where} ({lost} bytes ' \
               'dropped)'
