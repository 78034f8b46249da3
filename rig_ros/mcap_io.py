"""MCAP recording of ROS 2 messages with full message definitions (ros2msg schemas).

The schema of each topic is its .msg text followed by every nested type's text, in
the concatenated form rosbag2's MCAP storage writes, so rosbags, Foxglove and
``ros2 bag`` can decode the file without the package installed. Each channel carries
rosbag2's metadata too: ``offered_qos_profiles`` (the publishers' QoS, which
``ros2 bag play`` offers again) and, when known, ``topic_type_hash``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from rig_ros_common.recording import (
    LOOP_STEP_FIELDS,
    METADATA_NAME,
    RecordingTally,
    loop_step_of_cdr,
)

_SEPARATOR = "=" * 80
_PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}


def _msg_text(type_name: str) -> str:
    from ament_index_python.packages import get_package_share_directory

    package, _, name = type_name.partition("/")
    path = Path(get_package_share_directory(package)) / "msg" / f"{name}.msg"
    return path.read_text()


def _nested_types(package: str, text: str) -> list[str]:
    """Complex field types of a .msg text, as pkg/Type."""
    found = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0:2][-1]:
            continue
        field_type = re.sub(r"\[.*\]$", "", line.split()[0])
        field_type = re.sub(r"<=\d+$", "", field_type)
        if field_type in _PRIMITIVES:
            continue
        if "/" not in field_type:
            field_type = "std_msgs/Header" if field_type == "Header" else f"{package}/{field_type}"
        found.append(field_type.replace("/msg/", "/"))
    return found


def message_definition(type_name: str) -> str:
    """Full ros2msg definition of ``pkg/Type`` with its dependencies appended."""
    main = _msg_text(type_name)
    parts, seen = [main], {type_name}
    queue = _nested_types(type_name.split("/")[0], main)
    while queue:
        dependency = queue.pop(0)
        if dependency in seen:
            continue
        seen.add(dependency)
        text = _msg_text(dependency)
        parts.append(f"{_SEPARATOR}\nMSG: {dependency}\n{text}")
        queue.extend(_nested_types(dependency.split("/")[0], text))
    return "\n".join(parts)


def type_name_of(msg) -> str:
    """'pkg/msg/Type' of a message instance, as rosbag2 names schemas."""
    module = type(msg).__module__.split(".")[0]
    return f"{module}/msg/{type(msg).__name__}"


def _duration(value) -> dict[str, int]:
    """An rclpy Duration as rmw_time_t's {sec, nsec} (RMW_DURATION_INFINITE stays itself:
    9223372036 s 854775807 ns, as the DDS reports it)."""
    sec, nsec = divmod(int(value.nanoseconds), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def offered_qos_profiles_yaml(profiles) -> str:
    """The ``offered_qos_profiles`` channel metadata rosbag2 writes: a YAML list of QoS
    profiles in metadata version 9's form (policy names, durations as {sec, nsec}), as
    ``rosbag2_storage::serialize_rclcpp_qos_vector`` (rosbag2 Jazzy, qos.cpp) does.

    ``profiles``: rclpy QoSProfile objects, e.g. ``info.qos_profile`` of each publisher
    from ``node.get_publishers_info_by_topic(topic)``.
    """
    import yaml

    def policy(value) -> str:  # HistoryPolicy.KEEP_LAST -> keep_last, as rmw's *_to_str
        return value.name.lower()

    return yaml.safe_dump(
        [
            {
                "history": policy(p.history),
                "depth": int(p.depth),
                "reliability": policy(p.reliability),
                "durability": policy(p.durability),
                "deadline": _duration(p.deadline),
                "lifespan": _duration(p.lifespan),
                "liveliness": policy(p.liveliness),
                "liveliness_lease_duration": _duration(p.liveliness_lease_duration),
                "avoid_ros_namespace_conventions": bool(p.avoid_ros_namespace_conventions),
            }
            for p in profiles
        ],
        sort_keys=False,
        default_flow_style=False,
    )


class _CheckpointFile:
    """The output stream the MCAP writer writes into: bytes wait in memory and reach the
    file only at a checkpoint, in one ``os.pwrite`` together with a provisional summary
    and footer (see :class:`RosMcapWriter`), so the file on disk always ends in a footer.
    """

    def __init__(self, path: Path) -> None:
        import os

        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.committed = 0  # bytes of the data section on disk
        self.on_disk = 0  # size of the file (data section + provisional tail)
        self.pending = bytearray()

    def write(self, data) -> int:
        self.pending += data
        return len(data)

    def tell(self) -> int:
        return self.committed + len(self.pending)

    def flush(self) -> None:
        """Nothing: the writer flushes after each chunk, the file is written at checkpoints."""

    def commit(self, tail: bytes = b"") -> None:
        """Write the pending bytes (the data section so far) and ``tail`` (a provisional
        summary and footer, not kept: the next commit overwrites it) from the end of the
        data section, then cut the file at their end."""
        import os

        data = bytes(self.pending) + tail
        written = 0
        while written < len(data):
            written += os.pwrite(self.fd, data[written:], self.committed + written)
        end = self.committed + len(data)
        if end < self.on_disk:
            os.ftruncate(self.fd, end)
        self.on_disk = end
        self.committed += len(self.pending)
        self.pending.clear()

    def close(self) -> None:
        import os

        os.close(self.fd)


class _OffsetBuffer:
    """A byte buffer whose tell() starts at ``offset``: where a provisional tail will sit."""

    def __init__(self, offset: int) -> None:
        self.offset = offset
        self.data = bytearray()

    def write(self, data) -> int:
        self.data += data
        return len(data)

    def tell(self) -> int:
        return self.offset + len(self.data)

    def flush(self) -> None:
        pass


def _provisional_tail(writer, offset: int, metadata: tuple[str, dict[str, str]] | None) -> bytes:
    """What ``writer.finish()`` would append at ``offset`` (a metadata record if given,
    DataEnd, the summary with every chunk index, the footer, the magic), computed on a
    shallow copy so the real writer goes on writing chunks.

    The mcap package (pinned, requirements/constraints.txt) has no public call for a
    summary of a file still being written; the copy replaces the four containers finish()
    and add_metadata() change (stream, record builder, summary offsets, metadata indexes,
    statistics). test/integration/test_recorder.py reads such a tail back, so a change of the mcap
    package's internals fails a test instead of writing a bad file.
    """
    import copy
    import dataclasses

    from mcap.data_stream import RecordBuilder

    tail = copy.copy(writer)
    buffer = _OffsetBuffer(offset)
    stats = writer._Writer__statistics
    tail._Writer__stream = buffer
    tail._Writer__should_close = False
    tail._Writer__record_builder = RecordBuilder()
    tail._Writer__summary_offsets = []
    tail._Writer__metadata_indexes = list(writer._Writer__metadata_indexes)
    tail._Writer__statistics = dataclasses.replace(
        stats, channel_message_counts=dict(stats.channel_message_counts)
    )
    if metadata is not None:
        tail.add_metadata(*metadata)
    tail.finish()
    return bytes(buffer.data)


class RosMcapWriter:
    """Append ROS 2 messages to an MCAP file, one channel per topic.

    :meth:`offer` gives a topic's publishers' QoS profiles (and type hash) before its
    first message; a topic never offered gets an empty profile list ("[]"), which
    ``ros2 bag play`` reads as "use the default QoS".

    SIGKILL-safe: at least every ``checkpoint_interval_s`` of wall time (checked on each
    write, and by :meth:`maybe_checkpoint` from a timer when no message comes) the chunk
    in progress is closed and written together with a provisional summary and footer, in
    one write from the end of the data section. The file on disk is therefore always a
    complete MCAP file that ends at the last checkpoint: a process killed between
    checkpoints loses at most that interval, and every reader (mcap, rosbags, Foxglove,
    ``ros2 bag``) opens what is left without a recovery step. ``provisional_metadata``
    (a callable returning (name, dict)) adds a metadata record to each provisional tail.
    """

    def __init__(
        self,
        path: str | Path,
        checkpoint_interval_s: float = 0.5,
        provisional_metadata=None,
    ) -> None:
        import time

        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = _CheckpointFile(self.path)
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="roller_rig")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._metadata: dict[str, dict[str, str]] = {}
        self.counts: dict[str, int] = {}
        self.checkpoint_interval_s = checkpoint_interval_s
        self.provisional_metadata = provisional_metadata
        self.checkpoints = 0
        self._last_checkpoint = time.monotonic()
        self.checkpoint()  # a valid (empty) file from the start

    def offer(self, topic: str, qos_profiles, type_hash: str = "") -> None:
        """Record the QoS profiles ``topic``'s publishers offer (rclpy QoSProfile objects)
        and its type hash (``RIHS01_…``; "" if unknown) for its channel's metadata."""
        if topic in self._channels:
            raise ValueError(f"{topic}: offer its QoS before its first message")
        metadata = {"offered_qos_profiles": offered_qos_profiles_yaml(qos_profiles)}
        if type_hash:
            metadata["topic_type_hash"] = type_hash
        self._metadata[topic] = metadata

    def _channel(self, topic: str, full_name: str) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            if full_name not in self._schemas:
                short = full_name.replace("/msg/", "/")
                self._schemas[full_name] = self._writer.register_schema(
                    name=full_name, encoding="ros2msg", data=message_definition(short).encode()
                )
            channel = self._channels[topic] = self._writer.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=self._schemas[full_name],
                metadata=self._metadata.get(topic, {"offered_qos_profiles": "[]\n"}),
            )
            self.counts[topic] = 0
        return channel

    def write(self, topic: str, msg, log_time_ns: int | None = None) -> None:
        """Serialize and append a message (``log_time_ns``: when it was received; now)."""
        from rclpy.serialization import serialize_message

        self.write_serialized(topic, type_name_of(msg), serialize_message(msg), log_time_ns)

    def write_serialized(
        self,
        topic: str,
        type_name: str,
        data: bytes,
        log_time_ns: int | None = None,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append a message already in CDR (a raw subscription's bytes) of ``type_name``
        ('pkg/msg/Type'); times in ns since the epoch (default: now)."""
        import time

        channel = self._channel(topic, type_name)
        stamp = time.time_ns() if log_time_ns is None else log_time_ns
        self._writer.add_message(
            channel_id=channel,
            log_time=stamp,
            publish_time=stamp if publish_time_ns is None else publish_time_ns,
            data=data,
            sequence=self.counts[topic],
        )
        self.counts[topic] += 1
        if time.monotonic() - self._last_checkpoint >= self.checkpoint_interval_s:
            self.checkpoint()

    def maybe_checkpoint(self) -> bool:
        """Checkpoint if the interval has passed since the last one (for a timer)."""
        import time

        if time.monotonic() - self._last_checkpoint >= self.checkpoint_interval_s:
            self.checkpoint()
            return True
        return False

    def checkpoint(self) -> None:
        """Close the chunk in progress and write it, with a provisional summary and
        footer, to the file (class docstring)."""
        import time

        self._writer.flush()
        metadata = self.provisional_metadata() if self.provisional_metadata else None
        self._stream.commit(_provisional_tail(self._writer, self._stream.tell(), metadata))
        self.checkpoints += 1
        self._last_checkpoint = time.monotonic()

    @property
    def bytes_on_disk(self) -> int:
        return self._stream.on_disk

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (str → str) in the file (e.g. the recorder's final counts)."""
        self._writer.add_metadata(name, values)

    def close(self) -> None:
        self._writer.finish()
        self._stream.commit()
        self._stream.close()


@dataclass
class RecoveryReport:
    """What :func:`recover_mcap` kept of a damaged file."""

    source_bytes: int
    intact_bytes: int  # the leading part of the source read without error
    messages: int
    topics: dict[str, int]
    first_log_time_ns: int
    last_log_time_ns: int
    stopped: str  # why reading stopped: "footer" (the file was complete) or the error
    tally: RecordingTally

    def line(self, source: str | Path, target: str | Path) -> str:
        span = (self.last_log_time_ns - self.first_log_time_ns) / 1e9 if self.messages else 0.0
        return (
            f"recovered {self.messages} messages ({span:.3f} s of log time) from "
            f"{self.intact_bytes} of {self.source_bytes} bytes of {source} into {target}; "
            f"read stopped at: {self.stopped}"
        )


def recover_mcap(source: str | Path, target: str | Path) -> RecoveryReport:
    """Rewrite the intact leading part of a (truncated, torn or unfinished) MCAP file as a
    complete one: every whole record up to the first that cannot be read (a chunk is kept
    only if it decompresses and its CRC matches), with a fresh summary and footer.

    Reading and writing are the mcap package's (StreamReader, breakup_chunk, Writer); this
    only maps schema and channel ids across. Metadata records are copied except the
    recorder's own (METADATA_NAME), which is recounted from the messages kept and marked
    ``complete: false`` with ``recovered: true``.
    """
    from mcap.records import (
        Attachment,
        Channel,
        Chunk,
        DataEnd,
        Footer,
        Header,
        Message,
        Metadata,
        Schema,
    )
    from mcap.stream_reader import StreamReader, breakup_chunk
    from mcap.writer import CompressionType, Writer

    source, target = Path(source), Path(target)
    if source.resolve() == target.resolve():
        raise ValueError(f"{target}: the output must not be the file being recovered")
    tally = RecordingTally()
    topics: dict[str, int] = {}
    schemas: dict[int, int] = {}
    schema_names: dict[int, str] = {}
    channels: dict[int, int] = {}
    channel_topics: dict[int, tuple[str, str]] = {}
    kept_metadata: list[tuple[str, dict[str, str]]] = []
    times = [0, 0]
    messages = 0
    intact = 0
    stopped = "end of file"
    writer = None
    with open(source, "rb") as stream, open(target, "wb") as out:

        def add(record) -> None:
            nonlocal writer, messages
            if isinstance(record, Header):
                writer = Writer(out, compression=CompressionType.ZSTD)
                writer.start(profile=record.profile, library=record.library or "roller_rig")
            elif writer is None:
                raise ValueError("no MCAP header record")
            elif isinstance(record, Schema):
                if record.id not in schemas:
                    schemas[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data
                    )
                    schema_names[record.id] = record.name
            elif isinstance(record, Channel):
                if record.id not in channels:
                    channels[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schemas.get(record.schema_id, 0),
                        dict(record.metadata),
                    )
                    channel_topics[record.id] = (
                        record.topic,
                        schema_names.get(record.schema_id, ""),
                    )
            elif isinstance(record, Message):
                writer.add_message(
                    channels[record.channel_id],
                    record.log_time,
                    record.data,
                    record.publish_time,
                    record.sequence,
                )
                topic, type_name = channel_topics[record.channel_id]
                topics[topic] = topics.get(topic, 0) + 1
                if type_name in LOOP_STEP_FIELDS:
                    try:
                        tally.observe(topic, *loop_step_of_cdr(record.data))
                    except ValueError:
                        tally.observe_other(topic)
                else:
                    tally.observe_other(topic)
                times[0] = record.log_time if messages == 0 else min(times[0], record.log_time)
                times[1] = max(times[1], record.log_time)
                messages += 1
            elif isinstance(record, Metadata):
                if record.name != METADATA_NAME:
                    kept_metadata.append((record.name, dict(record.metadata)))
            elif isinstance(record, Attachment):
                writer.add_attachment(
                    record.log_time, record.create_time, record.name, record.media_type, record.data
                )

        reader = StreamReader(stream, emit_chunks=True, validate_crcs=False)
        try:
            for record in reader.records:
                if isinstance(record, (DataEnd, Footer)):
                    stopped = "footer (the file was complete)"
                    break
                if isinstance(record, Chunk):
                    for item in breakup_chunk(record, validate_crc=True):  # whole or none
                        add(item)
                else:
                    add(record)
                intact = stream.tell()
        except Exception as error:  # noqa: BLE001 - any unreadable record ends the intact part
            stopped = f"{type(error).__name__} {error}".strip() + f" after byte {intact}"
        if writer is None:
            out.close()
            target.unlink()
            raise ValueError(f"{source}: not an MCAP file (no header record)")
        for name, values in kept_metadata:
            writer.add_metadata(name, values)
        writer.add_metadata(METADATA_NAME, {**tally.metadata(complete=False), "recovered": "true"})
        writer.finish()
    return RecoveryReport(
        source_bytes=source.stat().st_size,
        intact_bytes=intact,
        messages=messages,
        topics=topics,
        first_log_time_ns=times[0],
        last_log_time_ns=times[1],
        stopped=stopped,
        tally=tally,
    )
