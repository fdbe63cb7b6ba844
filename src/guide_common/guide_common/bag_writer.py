"""Write session bags with rosbags: one connection per session topic, closed cleanly on faults."""

import pathlib

from rosbags.rosbag2 import StoragePlugin, Writer

from guide_common import bag_layout

STORAGE = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


class SessionWriter:
    """A rosbag2 bag holding the session topics; use as a context manager."""

    def __init__(self, path, storage: str = 'mcap', topics=None):
        if storage not in STORAGE:
            raise ValueError(f'storage must be one of {sorted(STORAGE)}, not {storage!r}')
        self.path = pathlib.Path(path)
        self.storage = storage
        self.topics = dict(topics or bag_layout.TOPICS)
        self._writer = None
        self._connections = {}
        self.messages = 0
        self.bytes = 0

    def open(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        store = bag_layout.typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGE[self.storage])
        self._writer.open()
        for topic, msgtype in self.topics.items():
            self._connections[topic] = self._writer.add_connection(topic, msgtype,
                                                                   typestore=store)
        return self

    def write(self, topic: str, stamp_ns: int, data):
        """Write one CDR-serialised message at log time stamp_ns."""
        self._writer.write(self._connections[topic], int(stamp_ns), bytes(data))
        self.messages += 1
        self.bytes += len(data)

    def close(self):
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()
