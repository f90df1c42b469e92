"""``metadata.yaml`` of a rosbag2 bag, version 9 (ROS 2 Jazzy)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tstbi_ros.bag.errors import BagError
from tstbi_ros.bag.qos import QosDict, load_profiles

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9


@dataclass
class TopicRecord:
    """What metadata.yaml says of one topic."""

    name: str
    type: str
    offered_qos_profiles: list[QosDict]
    type_description_hash: str
    message_count: int = 0


@dataclass
class BagMetadata:
    """The content of metadata.yaml; times in nanoseconds since the epoch."""

    relative_file_paths: list[str]
    start_ns: int
    end_ns: int
    topics: list[TopicRecord] = field(default_factory=list)
    compression_format: str = ""
    compression_mode: str = ""
    ros_distro: str = "jazzy"
    custom_data: dict[str, str] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics)

    def to_dict(self) -> dict[str, Any]:
        duration = max(0, self.end_ns - self.start_ns)
        return {
            "rosbag2_bagfile_information": {
                "version": METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": self.start_ns},
                "message_count": self.message_count,
                "topics_with_message_count": [
                    {
                        "topic_metadata": {
                            "name": t.name,
                            "type": t.type,
                            "serialization_format": "cdr",
                            "offered_qos_profiles": t.offered_qos_profiles,
                            "type_description_hash": t.type_description_hash,
                        },
                        "message_count": t.message_count,
                    }
                    for t in self.topics
                ],
                "compression_format": self.compression_format,
                "compression_mode": self.compression_mode,
                "relative_file_paths": list(self.relative_file_paths),
                "files": [
                    {
                        "path": p,
                        "starting_time": {"nanoseconds_since_epoch": self.start_ns},
                        "duration": {"nanoseconds": duration},
                        "message_count": self.message_count,
                    }
                    for p in self.relative_file_paths
                ],
                "custom_data": dict(self.custom_data),
                "ros_distro": self.ros_distro,
            }
        }

    def write(self, bag_dir: Path) -> None:
        """Write metadata.yaml atomically (a reader never sees half a file)."""
        tmp = bag_dir / (METADATA_FILE + ".tmp")
        tmp.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False), encoding="utf-8")
        tmp.replace(bag_dir / METADATA_FILE)


def read_metadata(bag_dir: Path) -> BagMetadata:
    """Parse ``bag_dir/metadata.yaml``; errors name the file and the key."""
    path = bag_dir / METADATA_FILE
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise BagError(f"{path}: not a text file (byte {exc.start} is not UTF-8)") from None
    except yaml.YAMLError as exc:
        raise BagError(f"{path}: not valid YAML: {exc}") from None
    try:
        info = doc["rosbag2_bagfile_information"]
        version = int(info["version"])
        storage = info.get("storage_identifier", "")
        if storage != "mcap":
            raise BagError(
                f"{path}: storage_identifier is {storage!r}; only 'mcap' bags are supported"
            )
        start = int(info["starting_time"]["nanoseconds_since_epoch"])
        duration = int(info["duration"]["nanoseconds"])
        topics = []
        for entry in info.get("topics_with_message_count") or []:
            meta = entry["topic_metadata"]
            qos = meta.get("offered_qos_profiles") or []
            if isinstance(qos, str):
                qos = load_profiles(qos)
            topics.append(
                TopicRecord(
                    name=str(meta["name"]),
                    type=str(meta["type"]),
                    offered_qos_profiles=qos,
                    type_description_hash=str(meta.get("type_description_hash", "")),
                    message_count=int(entry.get("message_count", 0)),
                )
            )
        files = [str(p) for p in info["relative_file_paths"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise BagError(
            f"{path}: not a rosbag2 metadata file (missing or invalid key {exc}); "
            "expected 'rosbag2_bagfile_information' with version, starting_time, duration, "
            "relative_file_paths"
        ) from None
    if version > METADATA_VERSION:
        raise BagError(f"{path}: metadata version {version} is newer than {METADATA_VERSION}")
    return BagMetadata(
        relative_file_paths=files,
        start_ns=start,
        end_ns=start + duration,
        topics=topics,
        compression_format=str(info.get("compression_format", "")),
        compression_mode=str(info.get("compression_mode", "")),
        ros_distro=str(info.get("ros_distro", "")),
        custom_data={str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
        if isinstance(info.get("custom_data"), dict)
        else {},
    )
