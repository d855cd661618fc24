"""Ground-truth recording: one rosbag2 bag (format version 9, Jazzy; SQLite3 storage) per trial.

:class:`BagRecorder` takes serialized (CDR) messages from any thread, or poses as plain
numbers, and writes them from its own writer thread with ``rosbags``. Every ``flush_period_s``
(0.25 s by default) the writer thread commits the SQLite transaction and atomically replaces
``metadata.yaml`` (write to a temporary file, then ``os.replace``), so at any instant the bag
directory holds a complete, consistent bag:

* a clean stop (:meth:`BagRecorder.close`, also run on SIGINT/SIGTERM by the node) writes
  everything;
* a killed process (SIGKILL, crash) leaves a bag that ``rosbags`` opens, holding **every
  message handed to** :meth:`BagRecorder.write` **more than one flush period before the kill**
  (the bound: at most ``flush_period_s`` of messages, plus those still queued if the disk was
  slower than the stream, are lost). SQLite's journal guarantees the database is never
  half-written; :func:`recover_bag` rolls back a transaction the kill interrupted mid-commit
  and rewrites the counts in ``metadata.yaml``.

An I/O error in the writer thread (disk full, directory removed, ...) ends the recording, not
the caller: the open transaction is rolled back, so the bag stays as of its last commit (it
opens with ``rosbags``); :attr:`BagRecorder.error` says why, and every later :meth:`write` is
dropped and counted in :attr:`BagRecorder.messages_dropped` instead of raising. A new
``BagRecorder`` (new path) can be started at any time. Messages are also dropped (counted),
never queued without bound, when more than ``max_queued`` wait for a disk slower than the
stream.

SQLite3 rather than MCAP because rosbags' MCAP writer puts the summary and footer at close, so
a killed MCAP recording would not open.

Example
-------
>>> rec = BagRecorder("trial_01", {"/odom": "nav_msgs/msg/Odometry"})     # doctest: +SKIP
>>> rec.open()
>>> rec.write_pose("/mocap/robot/pose", stamp_ns, (1.0, 0.0, 0.1), (0.0, 0.0, 0.0, 1.0))
>>> rec.write("/odom", cdr_bytes, timestamp_ns)      # e.g. from a raw rclpy subscription
>>> rec.close()
"""

from __future__ import annotations

import contextlib
import os
import queue
import sqlite3
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.writer import StoragePlugin

from articulated_common.bags import typestore
from articulated_common.stamps import split_ns

from .errors import NatNetError

__all__ = ["POSE_TYPE", "BagRecorder", "recover_bag"]

POSE_TYPE = "geometry_msgs/msg/PoseStamped"
_BAG_VERSION = 9
_STOP = object()


def _metadata(
    db_name: str, topics: Sequence[tuple[str, str, str, int]], start: int, end: int
) -> dict[str, Any]:
    """rosbag2 v9 metadata, the same fields rosbags' Writer.close writes."""
    count = sum(t[3] for t in topics)
    duration = max(0, end - start) if count else 0
    start = start if count else 0
    return {
        "rosbag2_bagfile_information": {
            "version": _BAG_VERSION,
            "storage_identifier": "sqlite3",
            "relative_file_paths": [db_name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": name,
                        "type": msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": dump_qos_v9([]),
                        "type_description_hash": digest,
                    },
                    "message_count": n,
                }
                for name, msgtype, digest, n in topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [
                {
                    "path": db_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": None,
            "ros_distro": "rosbags",
        }
    }


def _write_metadata_atomically(path: Path, metadata: dict[str, Any]) -> None:
    tmp = path / "metadata.yaml.tmp"
    with tmp.open("w", encoding="utf8") as f:
        yaml.safe_dump(metadata, f, default_flow_style=False)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path / "metadata.yaml")


class BagRecorder:
    """Writes one rosbag2 bag from any number of threads.

    Parameters
    ----------
    path : str or Path
        Bag directory to create (must not exist).
    topics : mapping of str to str, optional
        Topic name to message type, e.g. ``{"/odom": "nav_msgs/msg/Odometry"}``. More can be
        added with :meth:`add_topic`; :meth:`write_pose` adds its topic itself.
    flush_period_s : float
        Commit period: the most a kill can lose.
    max_queued : int
        Messages waiting for the disk beyond this are dropped (counted), not queued.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        topics: Mapping[str, str] | None = None,
        *,
        flush_period_s: float = 0.25,
        max_queued: int = 100_000,
    ) -> None:
        self.path = Path(path)
        self.flush_period_s = float(flush_period_s)
        self.typestore = typestore()
        self._topics: dict[str, str] = {}
        self._lock = threading.Lock()
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._opened = threading.Event()
        self.max_queued = int(max_queued)
        self.messages_committed = 0
        self.messages_queued = 0
        self.messages_dropped = 0
        self._written = 0  # messages taken off the queue by the writer thread
        for name, msgtype in (topics or {}).items():
            self.add_topic(name, msgtype)

    # -- API (any thread) ------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str) -> None:
        """Declare a topic and its type (``pkg/msg/Type``); idempotent for the same type."""
        if msgtype not in self.typestore.types:
            raise NatNetError(
                f"cannot record {name}: message type {msgtype!r} is unknown to rosbags' "
                "Jazzy typestore; give it as 'pkg/msg/Type'"
            )
        with self._lock:
            old = self._topics.get(name)
            if old is not None:
                if old != msgtype:
                    raise NatNetError(f"topic {name} is already recorded as {old}, not {msgtype}")
                return
            self._topics[name] = msgtype
        self._queue.put(("topic", name, msgtype))

    def has_topic(self, name: str) -> bool:
        """True if ``name`` was declared (cheap: for a per-message check)."""
        return name in self._topics

    @property
    def error(self) -> str:
        """Why recording stopped (``"OSError: [Errno 28] No space left on device"``), or ""."""
        exc = self._error
        return "" if exc is None else f"{type(exc).__name__}: {exc}"

    @property
    def failed(self) -> bool:
        """True once the writer thread stopped on an error (nothing more is written)."""
        return self._error is not None

    @property
    def topics(self) -> dict[str, str]:
        """Recorded topics and their types."""
        with self._lock:
            return dict(self._topics)

    def open(self) -> None:
        """Create the bag and start the writer thread (NatNetError if the path exists)."""
        if self._thread is not None:
            return
        if self.path.exists():
            raise NatNetError(f"bag {self.path} exists already: give a new path per trial")
        self._thread = threading.Thread(target=self._run, name="bag-recorder", daemon=True)
        self._thread.start()
        self._opened.wait(10.0)
        if self._error is not None:
            raise NatNetError(f"cannot create bag {self.path}: {self._error}") from self._error

    def write(self, topic: str, data: bytes | bytearray | memoryview, timestamp_ns: int) -> bool:
        """Queue one serialized (CDR) message; returns at once, True if queued.

        After a failure of the writer thread (:attr:`error`), or with ``max_queued`` messages
        waiting, the message is dropped and counted (:attr:`messages_dropped`), and False
        returned: a full disk never raises into the caller.

        Parameters
        ----------
        topic : str
            A topic given to the constructor or :meth:`add_topic`.
        data : bytes
            CDR bytes, e.g. from a raw rclpy subscription or ``rclpy.serialization``.
        timestamp_ns : int
            Bag time of the message (receive time, as ``ros2 bag record`` uses).
        """
        if self._thread is None and self._error is None:
            raise NatNetError("BagRecorder.write before open(): call open() first")
        if topic not in self._topics:
            raise NatNetError(f"topic {topic} was not declared: call add_topic(name, type) first")
        if self._error is not None or self.messages_queued - self._written >= self.max_queued:
            self.messages_dropped += 1
            return False
        self.messages_queued += 1
        self._queue.put((topic, bytes(data), int(timestamp_ns)))
        return True

    def write_pose(
        self,
        topic: str,
        stamp_ns: int,
        position: Sequence[float],
        orientation_xyzw: Sequence[float],
        *,
        frame_id: str = "mocap",
        timestamp_ns: int | None = None,
    ) -> bool:
        """Queue a ``geometry_msgs/msg/PoseStamped`` built from numbers (no rclpy needed).

        Parameters
        ----------
        topic : str
            E.g. ``/mocap/robot/pose`` (declared automatically).
        stamp_ns : int
            Header stamp (capture time), ns.
        position : sequence of 3 float
        orientation_xyzw : sequence of 4 float
        frame_id : str
        timestamp_ns : int, optional
            Bag time; defaults to ``stamp_ns``.
        """
        if topic not in self._topics:
            self.add_topic(topic, POSE_TYPE)
        t = self.typestore.types
        msg = t[POSE_TYPE](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](*split_ns(stamp_ns)),
                frame_id=frame_id,
            ),
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](
                    x=float(position[0]), y=float(position[1]), z=float(position[2])
                ),
                orientation=t["geometry_msgs/msg/Quaternion"](
                    x=float(orientation_xyzw[0]),
                    y=float(orientation_xyzw[1]),
                    z=float(orientation_xyzw[2]),
                    w=float(orientation_xyzw[3]),
                ),
            ),
        )
        data = self.typestore.serialize_cdr(msg, POSE_TYPE)
        return self.write(topic, data, stamp_ns if timestamp_ns is None else timestamp_ns)

    def flush(self, timeout_s: float = 10.0) -> None:
        """Block until every message queued so far is committed to disk.

        Raises NatNetError if the recording failed (before or during the flush).
        """
        if self._thread is None:
            return
        done = threading.Event()
        self._queue.put(("flush", done))
        if not done.wait(timeout_s):
            raise NatNetError(f"bag {self.path}: flush did not finish within {timeout_s} s")
        if self._error is not None:
            raise NatNetError(f"bag {self.path}: recording failed: {self.error}")

    def close(self) -> None:
        """Write everything, finish the bag (metadata.yaml with final counts), stop the thread."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        self._queue.put(_STOP)
        thread.join(timeout=30.0)

    def __enter__(self) -> BagRecorder:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writer thread ---------------------------------------------------------------------
    def _run(self) -> None:
        try:
            writer = Writer(self.path, version=_BAG_VERSION, storage_plugin=StoragePlugin.SQLITE3)
            writer.open()
            # keep uncommitted pages in memory: the database file changes only at commit
            writer.storage.conn.execute("PRAGMA cache_spill=OFF")  # type: ignore[union-attr]
            connections: dict[str, Any] = {}
            counts: dict[str, int] = {}
            span = [2**63 - 1, 0]
            db_name = f"{self.path.name}.db3"

            def add(name: str, msgtype: str) -> None:
                if name not in connections:
                    connections[name] = writer.add_connection(
                        name, msgtype, typestore=self.typestore
                    )
                    counts[name] = 0

            def commit() -> None:
                writer.storage.conn.commit()  # type: ignore[union-attr]
                meta = _metadata(
                    db_name,
                    [(n, c.msgtype, c.digest, counts[n]) for n, c in connections.items()],
                    span[0],
                    span[1],
                )
                _write_metadata_atomically(self.path, meta)
                self.messages_committed = sum(counts.values())

            for name, msgtype in self.topics.items():
                add(name, msgtype)
            commit()
        except BaseException as exc:
            self._error = exc
            self._opened.set()
            return
        self._opened.set()

        next_flush = time.monotonic() + self.flush_period_s
        dirty = False
        try:
            while True:
                try:
                    item = self._queue.get(timeout=max(0.0, next_flush - time.monotonic()))
                except queue.Empty:
                    item = None
                if item is _STOP:
                    break
                if item is not None:
                    if item[0] not in ("topic", "flush"):
                        self._written += 1
                    if item[0] == "topic":
                        add(item[1], item[2])
                        dirty = True
                    elif item[0] == "flush":
                        commit()
                        dirty = False
                        item[1].set()
                    else:
                        topic, data, ts = item
                        writer.write(connections[topic], ts, data)
                        counts[topic] += 1
                        span[0] = min(span[0], ts)
                        span[1] = max(span[1], ts)
                        dirty = True
                if time.monotonic() >= next_flush:
                    if dirty:
                        commit()
                        dirty = False
                    next_flush = time.monotonic() + self.flush_period_s
            writer.close()  # commits, writes the final metadata.yaml (rosbags)
            self.messages_committed = sum(counts.values())
        except BaseException as exc:  # disk full, ...: keep what is committed
            self._error = exc
            with contextlib.suppress(Exception):
                writer.abort()  # rolls the open transaction back: the bag is as last committed
            with contextlib.suppress(OSError):
                (self.path / "metadata.yaml.tmp").unlink(missing_ok=True)
            while True:  # release flush() callers; drop what was queued
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is not _STOP and item[0] == "flush":
                    item[1].set()
                elif item is not _STOP and item[0] != "topic":
                    self.messages_dropped += 1


def recover_bag(path: str | os.PathLike[str]) -> int:
    """Make a bag left by a killed recorder complete again; returns its message count.

    Opens the database read-write once (SQLite rolls back a transaction a kill interrupted
    while committing) and rewrites ``metadata.yaml`` with the counts and time span found in it.
    A bag closed cleanly is left as it is (the same counts are written back).
    """
    path = Path(path)
    db = path / f"{path.name}.db3"
    if not db.is_file():
        raise NatNetError(f"{db} not found: not a bag written by BagRecorder")
    conn = sqlite3.connect(db)
    try:
        rows = conn.execute(
            "SELECT topics.name, topics.type, topics.type_description_hash, COUNT(messages.id) "
            "FROM topics LEFT JOIN messages ON messages.topic_id = topics.id "
            "GROUP BY topics.id ORDER BY topics.id"
        ).fetchall()
        start, end = conn.execute("SELECT MIN(timestamp), MAX(timestamp) FROM messages").fetchone()
    finally:
        conn.close()
    topics = [(str(a), str(b), str(c), int(d)) for a, b, c, d in rows]
    _write_metadata_atomically(path, _metadata(db.name, topics, start or 0, end or 0))
    return sum(t[3] for t in topics)
