"""Write a rosbag2 bag (metadata.yaml v9 + one zstd-chunked MCAP file).

Messages are stored as the CDR bytes they arrived in (4-byte encapsulation header included).
A chunk is closed when it reaches ``chunk_size_bytes`` or when ``flush()`` is called (the
recorder does so every second), and the file is flushed then, so a process killed mid-run leaves
every complete chunk readable (``tstbi bag reindex`` restores summary and metadata.yaml).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Self

from mcap.writer import CompressionType, Writer

from tstbi_ros import __version__
from tstbi_ros.bag.errors import BagError
from tstbi_ros.bag.metadata import BagMetadata, TopicRecord
from tstbi_ros.bag.msgdef import MessageDefinition
from tstbi_ros.bag.qos import QosDict, dump_profiles

LIBRARY = f"tstbi_ros {__version__}"


@dataclass
class _Topic:
    channel_id: int
    record: TopicRecord


def prepare_bag_dir(path: Path, *, overwrite: bool) -> None:
    """Create an empty bag folder; refuse an existing one unless ``overwrite``."""
    if path.exists():
        if not overwrite:
            raise BagError(
                f"{path}: already exists; refusing to overwrite a bag (use --overwrite)"
            )
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
    path.mkdir(parents=True)


class BagWriter:
    """A rosbag2 MCAP bag being written; use as a context manager or call ``close()``."""

    def __init__(
        self,
        path: Path | str,
        *,
        overwrite: bool = False,
        chunk_size_bytes: int = 1 << 20,
        compression: str = "zstd",
    ) -> None:
        self.path = Path(path)
        if compression not in ("zstd", "lz4", "none"):
            raise BagError(f"compression {compression!r} is not one of zstd, lz4, none")
        prepare_bag_dir(self.path, overwrite=overwrite)
        self.file_name = f"{self.path.name}_0.mcap"
        self._stream = open(self.path / self.file_name, "wb")  # noqa: SIM115 (closed in close)
        self._writer = Writer(
            self._stream,
            chunk_size=chunk_size_bytes,
            compression={
                "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE,
            }[compression],
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        self._compression = "" if compression == "none" else compression
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._sequence = 0
        self.custom_data: dict[str, str] = {}  # into metadata.yaml's custom_data
        self.closed = False

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def topics(self) -> dict[str, TopicRecord]:
        return {name: t.record for name, t in self._topics.items()}

    def add_topic(
        self,
        name: str,
        msgdef: MessageDefinition,
        offered_qos_profiles: list[QosDict],
    ) -> None:
        """Register a topic (idempotent for the same type; a second type is an error)."""
        if name in self._topics:
            known = self._topics[name].record.type
            if known != msgdef.type_name:
                raise BagError(
                    f"{self.path}: topic {name} is already recorded as {known}, "
                    f"not {msgdef.type_name}"
                )
            return
        schema_id = self._schemas.get(msgdef.type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=msgdef.type_name, encoding="ros2msg", data=msgdef.text.encode("utf-8")
            )
            self._schemas[msgdef.type_name] = schema_id
        channel_id = self._writer.register_channel(
            topic=name,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={
                "offered_qos_profiles": dump_profiles(offered_qos_profiles),
                "topic_type_hash": msgdef.type_hash,
            },
        )
        self._topics[name] = _Topic(
            channel_id,
            TopicRecord(name, msgdef.type_name, list(offered_qos_profiles), msgdef.type_hash),
        )

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int = 0) -> None:
        """Append one serialized message; ``log_time_ns`` is the receive time."""
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f"{self.path}: topic {topic} was not added before writing")
        self._writer.add_message(
            channel_id=entry.channel_id,
            log_time=log_time_ns,
            data=data,
            publish_time=publish_time_ns or log_time_ns,
            sequence=self._sequence,
        )
        self._sequence += 1
        entry.record.message_count += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        self._end_ns = max(self._end_ns, log_time_ns)

    def flush(self) -> None:
        """Close the chunk in progress and push everything to the OS."""
        self._writer.flush()

    def metadata(self) -> BagMetadata:
        start = self._start_ns if self._start_ns is not None else 0
        return BagMetadata(
            relative_file_paths=[self.file_name],
            start_ns=start,
            end_ns=max(start, self._end_ns),
            topics=[t.record for t in self._topics.values()],
            compression_format="",
            compression_mode="",  # compression is inside the MCAP chunks
            custom_data=dict(self.custom_data),
        )

    def close(self) -> None:
        """Write the MCAP summary and footer, then metadata.yaml."""
        if self.closed:
            return
        self.closed = True
        self._writer.finish()
        self._stream.close()
        self.metadata().write(self.path)
