"""ROS bags through rosbags (pure Python, no ROS install): the topics a bag holds and its decoded messages.

``open_bag(path) -> Bag`` reads
- a ROS 1 ``.bag`` file (version 2.0);
- a ROS 2 bag: a folder with ``metadata.yaml`` and sqlite3 (``.db3``) or MCAP (``.mcap``) storage files, or one such
  storage file on its own.

A cut bag (the recorder was killed, the disk filled up) is read up to what is complete, and ``Bag.cut`` says so:
- a ROS 1 bag whose index is missing (the recorder writes it last): its chunks in file order, up to the last
  complete one;
- an MCAP file without its summary and footer (written last): its records in file order, up to the last complete
  one;
- a ROS 2 folder without ``metadata.yaml`` (written last): its storage files, read directly (sqlite3 keeps every
  committed row; an MCAP file as above).

Message types are named in the ROS 2 form (``sensor_msgs/msg/PointCloud2``) for ROS 1 bags too. Messages are decoded
with the definitions the bag carries (ROS 1 and MCAP always, sqlite3 from Iron on), else with ROS 2 Humble's
standard types; fields are read by name, so both ROS versions' layouts of a message serve alike.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO, Collection, Iterator

from spot_vapor.config import ConfigError

ROS1_MAGIC = b"#ROSBAG V2.0\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"
STORAGE_SUFFIXES = (".db3", ".mcap")


class BagError(ConfigError):
    """A bag cannot be read, or lacks what an import needs. The message names the bag."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: its name, message type (ROS 2 form) and number of messages (of the readable part)."""

    name: str
    msgtype: str
    count: int


class Bag:
    """An open bag. ``topics``: name -> TopicInfo. ``format``: "ROS 1", "ROS 2 sqlite3" or "ROS 2 MCAP". ``cut``: None
    for a whole bag, else what was missing and what is read of it. ``messages(topics)`` yields (topic, log time in
    ns, decoded message) of those topics; each call reads the bag again."""

    def __init__(self, path: Path, format: str, topics: dict[str, TopicInfo], cut: str | None, source):
        self.path, self.format, self.topics, self.cut = path, format, topics, cut
        self._source = source

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, Any]]:
        try:
            yield from self._source.messages(set(topics))
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 — rosbags' and the decoders' errors, each a bad message or record
            raise BagError(str(self.path), "", f"unreadable message ({type(exc).__name__}: {exc})") from None

    def close(self) -> None:
        self._source.close()

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_bag(path: str | Path) -> Bag:
    """Open a ROS 1 or ROS 2 bag (see the module docstring); a BagError names the path when it cannot be read."""
    path = Path(path)
    if not path.exists():
        raise BagError(str(path), "", "no such bag")
    if path.is_dir():
        storage = sorted(p for p in path.iterdir() if p.suffix in STORAGE_SUFFIXES)
        if not storage:
            raise BagError(str(path), "", "not a ROS 2 bag: no .db3 or .mcap storage file in this folder")
        fmt = "ROS 2 MCAP" if storage[0].suffix == ".mcap" else "ROS 2 sqlite3"
        if not (path / "metadata.yaml").exists():
            return _open_storage_files(path, storage, fmt, "metadata.yaml is missing (the recording did not end "
                                                           "cleanly): read its storage files directly")
        return _open_whole_or_cut(path, [path], fmt, storage)
    if path.suffix == ".bag":
        return _open_whole_or_cut(path, [path], "ROS 1", [path])
    if path.suffix in STORAGE_SUFFIXES:
        fmt = "ROS 2 MCAP" if path.suffix == ".mcap" else "ROS 2 sqlite3"
        return _open_whole_or_cut(path, [path], fmt, [path])
    raise BagError(str(path), "", "not a bag: expected a ROS 1 .bag file, a ROS 2 bag folder, or a .db3 or .mcap "
                                  "file")


def _open_whole_or_cut(path: Path, reader_paths: list[Path], fmt: str, storage: list[Path]) -> Bag:
    """rosbags' reader for a whole bag; its indexes missing or damaged, the records that are complete."""
    from rosbags.highlevel import AnyReaderError

    try:
        source = _RosbagsSource(reader_paths)
    except AnyReaderError as exc:
        if fmt == "ROS 2 sqlite3":         # no salvage for sqlite3: a damaged database is damaged
            raise BagError(str(path), "", f"unreadable bag ({exc})") from None
        part = "index" if fmt == "ROS 1" else "summary"
        cut = _salvage(path, storage, fmt, f"its {part} is missing or damaged (the recorder did not close it; "
                                           f"rosbags: {exc})")
        if cut is None:
            raise BagError(str(path), "", f"unreadable bag ({exc})") from None
        return cut
    except Exception as exc:  # noqa: BLE001 — whatever else rosbags or its storage libraries raise on a bad file
        raise BagError(str(path), "", f"unreadable bag ({type(exc).__name__}: {exc})") from None
    return Bag(path, fmt, source.topics(), None, source)


def _open_storage_files(path: Path, storage: list[Path], fmt: str, why: str) -> Bag:
    if fmt == "ROS 2 MCAP":
        bag = _salvage(path, storage, fmt, why)
        if bag is None:
            raise BagError(str(path), "", f"{why}, and they hold no complete message")
        return bag
    try:
        source = _RosbagsSource(storage)
    except Exception as exc:  # noqa: BLE001 — AnyReaderError, or what its storage libraries raise on a bad file
        raise BagError(str(path), "", f"{why}, and they are unreadable ({exc})") from None
    return Bag(path, fmt, source.topics(), why, source)


def _salvage(path: Path, storage: list[Path], fmt: str, why: str) -> Bag | None:
    """A Bag over the complete records of cut storage files, or None when none has a complete message."""
    scanner = _Ros1Scan if fmt == "ROS 1" else _McapScan
    try:
        source = _ScannedSource([scanner(p) for p in storage])
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 — a damaged record or message definition in what was read
        raise BagError(str(path), "", f"{why}, and what is left is unreadable ({type(exc).__name__}: {exc})") from None
    topics = source.topics()
    if not topics:
        return None
    kept = ", ".join(f"{s.path.name}: {s.stopped}" for s in source.scans)
    return Bag(path, fmt, topics, f"{why}; read up to the last complete record ({kept})", source)


# --- whole bags: rosbags' AnyReader ------------------------------------------------------------------------------

class _RosbagsSource:
    def __init__(self, paths: list[Path]):
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        # Bags that carry no message definitions (sqlite3 before Iron) decode with Humble's standard types.
        self.reader = AnyReader(paths, default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        self.reader.open()

    def topics(self) -> dict[str, TopicInfo]:
        return {name: TopicInfo(name, info.msgtype or "", info.msgcount)
                for name, info in self.reader.topics.items()}

    def messages(self, topics: set[str]):
        connections = [c for c in self.reader.connections if c.topic in topics]
        if not connections:
            return
        for connection, time_ns, raw in self.reader.messages(connections=connections):
            yield connection.topic, time_ns, self.reader.deserialize(raw, connection.msgtype)

    def close(self) -> None:
        self.reader.close()


# --- cut bags: their complete records, in file order --------------------------------------------------------------

@dataclass
class _Channel:
    topic: str
    msgtype: str
    definition: str          # the message definition text the bag carries ("" when none)
    definition_format: str   # "msg" or "idl"


class _ScannedSource:
    """Messages of storage files read record by record, decoded with the definitions they carry."""

    def __init__(self, scans: list):
        self.scans = scans
        self.counts: dict[tuple[str, str], int] = {}
        for scan in scans:
            for channel, _, _ in scan.records():
                key = (channel.topic, channel.msgtype)
                self.counts[key] = self.counts.get(key, 0) + 1
        self.typestore = self._typestore()

    def _typestore(self):
        from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

        types = {}
        for scan in self.scans:
            for channel in scan.channels.values():
                if channel.definition_format == "idl":
                    for idl in _idl_parts(channel.definition):
                        types.update(get_types_from_idl(idl))
                elif channel.definition:
                    types.update(get_types_from_msg(channel.definition, channel.msgtype))
        typestore = get_typestore(Stores.EMPTY if types else Stores.ROS2_HUMBLE)
        typestore.register(types)
        return typestore

    def topics(self) -> dict[str, TopicInfo]:
        return {topic: TopicInfo(topic, msgtype, count) for (topic, msgtype), count in sorted(self.counts.items())}

    def messages(self, topics: set[str]):
        for scan in self.scans:
            for channel, time_ns, raw in scan.records():
                if channel.topic in topics:
                    yield channel.topic, time_ns, scan.deserialize(self.typestore, raw, channel.msgtype)

    def close(self) -> None:
        pass


def _idl_parts(text: str) -> list[str]:
    """The IDL files of an MCAP ``ros2idl`` schema (several, each after a separator line and an ``IDL: name`` line)."""
    separator = "=" * 80 + "\n"
    if not text.startswith(separator + "IDL: "):
        return [text]
    return [part.split("\n", 1)[1] for part in text.split(separator)[1:]]


class _FileScan:
    """A storage file read record by record from its start: ``records()`` yields (channel, log time ns, raw message)
    and leaves in ``stopped`` how far it got; ``channels`` fills as it reads."""

    MAGIC, KIND = b"", ""
    DESERIALIZER = ""       # the typestore's method for this format's message encoding

    def __init__(self, path: Path):
        self.path = path
        self.channels: dict[int, _Channel] = {}
        self.stopped = "not read"

    def deserialize(self, typestore, raw: bytes, msgtype: str):
        return getattr(typestore, self.DESERIALIZER)(raw, msgtype)

    def _open(self) -> BinaryIO:
        f = open(self.path, "rb")
        if f.read(len(self.MAGIC)) != self.MAGIC:
            f.close()
            raise BagError(str(self.path), "", f"not {self.KIND}")
        return f


class _Ros1Scan(_FileScan):
    """A ROS 1 bag read chunk by chunk from the start, up to its last complete chunk (the index is not needed)."""

    MAGIC, KIND, DESERIALIZER = ROS1_MAGIC, "a ROS 1 bag (version 2.0)", "deserialize_ros1"

    def records(self) -> Iterator[tuple[_Channel, int, bytes]]:
        from rosbags.rosbag1.reader import Header, ReaderError, RecordType, decompressors, read_bytes, read_uint32

        with self._open() as f:
            chunks = 0
            while True:
                try:
                    header = Header.read(f)
                    data = read_bytes(f, read_uint32(f))
                    op = header.get_uint8("op")
                    if op == RecordType.CHUNK:
                        body = decompressors[header.get_string("compression")](data)
                except (ReaderError, KeyError, OSError, ValueError):
                    self.stopped = f"{chunks} complete chunks"     # the cut: a record ends before its length
                    return
                if op == RecordType.CHUNK:
                    chunks += 1
                    yield from self._chunk_records(BytesIO(body))
                elif op == RecordType.CONNECTION:
                    self._connection(header, data)
            # unreachable: the loop ends at the end of the file, where Header.read fails

    def _chunk_records(self, bio: BinaryIO):
        from rosbags.rosbag1.reader import Header, RecordType, read_bytes, read_uint32

        size = len(bio.getbuffer())
        while bio.tell() < size:
            header = Header.read(bio)
            data = read_bytes(bio, read_uint32(bio))
            op = header.get_uint8("op")
            if op == RecordType.CONNECTION:
                self._connection(header, data)
            elif op == RecordType.MSGDATA:
                channel = self.channels.get(header.get_uint32("conn"))
                if channel is not None:
                    yield channel, header.get_time("time"), data

    def _connection(self, header, data: bytes) -> None:
        from rosbags.rosbag1.reader import Header, normalize
        from rosbags.typesys.msg import normalize_msgtype

        fields = Header.read(BytesIO(struct.pack("<L", len(data)) + data))
        self.channels[header.get_uint32("conn")] = _Channel(
            normalize(header.get_string("topic")), normalize_msgtype(fields.get_string("type")),
            fields.get_string("message_definition"), "msg")


class _McapScan(_FileScan):
    """An MCAP file read record by record from the start, up to its last complete record (no summary needed)."""

    MAGIC, KIND, DESERIALIZER = MCAP_MAGIC, "an MCAP file", "deserialize_cdr"
    OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = 0x03, 0x04, 0x05, 0x06, 0x0F

    def __init__(self, path: Path):
        super().__init__(path)
        self._schemas: dict[int, tuple[str, str, str]] = {}

    def records(self) -> Iterator[tuple[_Channel, int, bytes]]:
        # rosbags' chunk decompression (zstd, lz4, none) with its CRC check
        from rosbags.rosbag2.storage_mcap import decompress

        with self._open() as f:
            records = 0
            while True:
                head = f.read(9)
                if len(head) < 9:
                    break
                op, length = head[0], struct.unpack("<Q", head[1:])[0]
                body = f.read(length)
                if len(body) < length:
                    break
                if op == self.OP_DATA_END:
                    break
                if op == self.OP_CHUNK:
                    try:
                        inner = self._chunk_body(body, decompress)
                    except Exception:   # noqa: BLE001 — a damaged chunk ends what is readable, like a cut one
                        break
                    yield from self._records_of(inner)
                else:
                    yield from self._records_of(head + body)
                records += 1
            self.stopped = f"{records} complete records"

    @staticmethod
    def _chunk_body(body: bytes, decompress) -> bytes:
        _start, _end, size, crc = struct.unpack_from("<QQQI", body, 0)
        name_length = struct.unpack_from("<I", body, 28)[0]
        compression = body[32:32 + name_length].decode()
        at = 32 + name_length
        data_length = struct.unpack_from("<Q", body, at)[0]
        data = body[at + 8:at + 8 + data_length]
        if len(data) < data_length:
            raise ValueError("chunk shorter than its length")
        return decompress(data, compression, size, crc) if compression else _checked(data, crc)

    def _records_of(self, data: bytes):
        at = 0
        while at + 9 <= len(data):
            op, length = data[at], struct.unpack_from("<Q", data, at + 1)[0]
            body = data[at + 9:at + 9 + length]
            at += 9 + length
            if op == self.OP_SCHEMA:
                schema_id = struct.unpack_from("<H", body, 0)[0]
                name, pos = _string(body, 2)
                encoding, pos = _string(body, pos)
                definition, _ = _string(body, pos)
                self._schemas[schema_id] = (name, encoding, definition)
            elif op == self.OP_CHANNEL:
                channel_id, schema_id = struct.unpack_from("<HH", body, 0)
                topic, pos = _string(body, 4)
                name, encoding, definition = self._schemas.get(schema_id, ("", "", ""))
                self.channels[channel_id] = _Channel(topic, name, definition,
                                                     "idl" if encoding == "ros2idl" else "msg")
            elif op == self.OP_MESSAGE:
                channel_id, _sequence, log_time = struct.unpack_from("<HIQ", body, 0)
                channel = self.channels.get(channel_id)
                if channel is not None:
                    yield channel, log_time, body[22:]


def _string(body: bytes, at: int) -> tuple[str, int]:
    length = struct.unpack_from("<I", body, at)[0]
    return body[at + 4:at + 4 + length].decode("utf-8"), at + 4 + length


def _checked(data: bytes, crc: int) -> bytes:
    if crc and zlib.crc32(data) != crc:
        raise ValueError("chunk checksum mismatch")
    return data
