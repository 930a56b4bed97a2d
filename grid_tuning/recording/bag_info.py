"""What a recording holds, as ``ros2 bag info`` shows it: :class:`BagInfo` and its
topics, the raw messages, and :class:`BagError` (what is wrong with a file and how much of
it can still be read)."""

from __future__ import annotations

import datetime as _dt
from dataclasses import asdict, dataclass, field
from pathlib import Path

import yaml

from grid_tuning.recording.qos import parse_profiles
from grid_tuning.recording.writer import ROSBAG2_METADATA_NAME


class BagError(Exception):
    """A recording that cannot be read as a whole: what is wrong and what could be read.

    Attributes: ``path``, ``problem`` (what is wrong), ``messages_recovered`` (messages that
    ``recover=True`` would still return), ``recovered_until_ns`` (log time of the last of them,
    None if none), ``valid_bytes`` (bytes up to the last intact record), ``size``.
    """

    def __init__(self, path, problem: str, *, messages_recovered: int = 0,
                 recovered_until_ns: int | None = None, valid_bytes: int = 0, size: int = 0):
        self.path = str(path)
        self.problem = problem
        self.messages_recovered = messages_recovered
        self.recovered_until_ns = recovered_until_ns
        self.valid_bytes = valid_bytes
        self.size = size
        super().__init__(str(self))

    def __str__(self) -> str:
        text = f"{self.path}: {self.problem}"
        if self.messages_recovered:
            text += (f"; {self.messages_recovered} message(s) can still be read (log times up "
                     f"to {format_time(self.recovered_until_ns)}, the first {self.valid_bytes} "
                     f"of {self.size} bytes are intact; read them with --recover)")
        else:
            text += "; no messages can be read from it"
        return text


@dataclass(frozen=True)
class RawMessage:
    """One recorded message as stored: CDR bytes and the two timestamps."""

    topic: str
    type_name: str
    log_time_ns: int  # receive time
    publish_time_ns: int  # send time
    sequence: int
    data: bytes


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a recording (one MCAP channel)."""

    name: str
    type: str
    message_count: int
    serialization_format: str
    offered_qos_profiles: list[dict]
    type_description_hash: str
    schema_encoding: str


@dataclass
class BagInfo:
    """What ``ros2 bag info`` shows about an MCAP file, plus all its metadata records."""

    path: str
    size_bytes: int
    complete: bool  # summary and footer present (the recorder finished the file)
    problem: str  # "" if complete and intact; otherwise what is wrong (recover=True)
    profile: str
    library: str
    storage_identifier: str
    ros_distro: str
    message_count: int
    start_ns: int | None
    end_ns: int | None
    chunk_count: int
    compression: str
    topics: list[TopicInfo] = field(default_factory=list)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)

    @property
    def duration_ns(self) -> int:
        if self.start_ns is None or self.end_ns is None:
            return 0
        return self.end_ns - self.start_ns

    @property
    def experiment_metadata(self) -> dict[str, dict[str, str]]:
        """The metadata records other than ``rosbag2``, by name (a later record wins)."""
        return {name: data for name, data in self.metadata if name != ROSBAG2_METADATA_NAME}

    @property
    def bag_metadata(self) -> dict | None:
        """The parsed ``rosbag2`` record (bag metadata version 9), None if absent."""
        for name, data in self.metadata:
            if name == ROSBAG2_METADATA_NAME and "serialized_metadata" in data:
                return yaml.safe_load(data["serialized_metadata"])
        return None

    def topic(self, name: str) -> TopicInfo:
        for info in self.topics:
            if info.name == name:
                return info
        raise KeyError(name)

    def to_dict(self) -> dict:
        data = asdict(self)
        data["duration_ns"] = self.duration_ns
        data["metadata"] = [{"name": name, "data": dict(values)} for name, values in self.metadata]
        return data

    def format(self, sizes: dict[str, int] | None = None) -> str:
        """A text report in the layout of ``ros2 bag info``; with ``sizes`` (bytes of
        message data by topic, :func:`topic_sizes`) each topic's ``Size Contribution``, as
        ``ros2 bag info -v`` prints it."""
        lines = [
            f"Files:             {Path(self.path).name}",
            f"Bag size:          {format_size(self.size_bytes)}",
            f"Storage id:        {self.storage_identifier}",
            f"ROS Distro:        {self.ros_distro or 'unknown'}",
            f"Duration:          {self.duration_ns / 1e9:.9f}s",
            f"Start:             {format_time(self.start_ns)}",
            f"End:               {format_time(self.end_ns)}",
            f"Messages:          {self.message_count}",
            f"Chunks:            {self.chunk_count} (compression: {self.compression})",
            f"Complete:          {'yes' if self.complete else 'NO - ' + self.problem}",
        ]
        prefix = "Topic information: "
        for info in sorted(self.topics, key=lambda t: t.name):
            qos = ", ".join(f"{p['reliability']}/{p['durability']}"
                            for p in info.offered_qos_profiles) or "none recorded"
            size = "" if sizes is None else \
                f"Size Contribution: {format_size(sizes.get(info.name, 0))} | "
            lines.append(f"{prefix}Topic: {info.name} | Type: {info.type} | "
                         f"Count: {info.message_count} | {size}Serialization Format: "
                         f"{info.serialization_format} | QoS: {qos}")
            prefix = " " * len(prefix)
        if not self.topics:
            lines.append(prefix)
        prefix = "Metadata:          "
        for name, data in self.metadata:
            if name == ROSBAG2_METADATA_NAME:
                lines.append(f"{prefix}{name}: bag metadata "
                             f"({len(data.get('serialized_metadata', ''))} bytes of YAML)")
            else:
                lines.append(f"{prefix}{name}:")
                lines.extend(f"{' ' * len(prefix)}  {key}: {_one_line(value)}"
                             for key, value in data.items())
            prefix = " " * len(prefix)
        return "\n".join(lines)


def _one_line(value: str, limit: int = 200) -> str:
    value = value.replace("\n", "\\n")
    return value if len(value) <= limit else value[:limit] + f"... ({len(value)} chars)"


def format_time(ns: int | None) -> str:
    if ns is None:
        return "-"
    stamp = _dt.datetime.fromtimestamp(ns // 10**9, tz=_dt.UTC)
    return f"{stamp:%b %d %Y %H:%M:%S}.{ns % 10**9:09d} UTC ({ns // 10**9}.{ns % 10**9:09d})"


def format_size(size: int) -> str:
    value = float(size)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.1f} {unit}" if unit != "B" else f"{size} B"
        value /= 1024
    return f"{size} B"


def topic_infos(schemas, channels, counts) -> list[TopicInfo]:
    infos = []
    for channel_id, channel in channels.items():
        schema = schemas.get(channel.schema_id)
        try:
            profiles = parse_profiles(channel.metadata.get("offered_qos_profiles", ""))
        except (ValueError, yaml.YAMLError):
            profiles = []
        infos.append(TopicInfo(
            name=channel.topic, type=schema.name if schema else "",
            message_count=counts.get(channel_id, 0),
            serialization_format=channel.message_encoding,
            offered_qos_profiles=profiles,
            type_description_hash=channel.metadata.get("topic_type_hash", ""),
            schema_encoding=schema.encoding if schema else ""))
    return infos


def ros_distro(metadata) -> str:
    for name, data in metadata:
        if name == ROSBAG2_METADATA_NAME:
            try:
                return str(yaml.safe_load(data.get("serialized_metadata", "")).get(
                    "ros_distro", ""))
            except (yaml.YAMLError, AttributeError):
                return ""
    return ""
