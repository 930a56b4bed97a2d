"""Recording ROS topics into an MCAP file, in-process (:class:`Recorder`) or as a node.

The recorder subscribes with ``raw=True`` and writes the CDR bytes as received, with the
DDS receive time as log time and the source (send) time as publish time. It polls the ROS
graph (every ``poll_period`` seconds) so topics that appear later are recorded too, and
subscribes to each topic with the QoS its publishers offer (rosbag2's rule: reliable if every
publisher is reliable, else best effort; transient local if every publisher is, else
volatile). Their offered profiles go into the channel metadata.

Experiment metadata arrive by :meth:`Recorder.add_metadata` or on the topic
``experiment_metadata`` (``std_msgs/String``, transient local) as JSON
``{"name": {"key": "value", ...}, ...}``; each name becomes an MCAP metadata record.
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Iterable, Mapping
from pathlib import Path

from grid_tuning.recording.writer import BagWriter

#: Topic on which any node can hand experiment metadata to the recorder (relative name).
METADATA_TOPIC = "experiment_metadata"


class Recorder:
    """Record topics of the graph ``node`` lives in into one MCAP file.

    ``node``: an rclpy node the recorder adds its subscriptions and a timer to (the caller
    spins it). ``output``: a path (a :class:`BagWriter` is made with ``writer_options``) or a
    :class:`BagWriter`. ``topics``: names to record (relative names are resolved in the
    node's namespace), or None for every topic discovered, hidden ones only if
    ``include_hidden``; ``regex``: also (or, without ``topics``, only) the topics it matches
    (``re.search``, as rosbag2's ``--regex``); ``exclude``: names never recorded,
    ``exclude_regex``: nor those it matches.
    """

    def __init__(
        self,
        node,
        output: str | Path | BagWriter,
        *,
        topics: Iterable[str] | None = None,
        exclude: Iterable[str] = (),
        include_hidden: bool = False,
        poll_period: float = 0.2,
        depth: int = 1000,
        metadata_topic: str | None = METADATA_TOPIC,
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        writer_options: Mapping | None = None,
        regex: str | None = None,
        exclude_regex: str | None = None,
    ):
        import re

        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self.node = node
        self._owns_writer = not isinstance(output, BagWriter)
        self.writer = BagWriter(output, **dict(writer_options or {})) if self._owns_writer \
            else output
        self._wanted = None if topics is None else {node.resolve_topic_name(t) for t in topics}
        self._exclude = {node.resolve_topic_name(t) for t in exclude}
        self._regex = re.compile(regex) if regex else None
        self._exclude_regex = re.compile(exclude_regex) if exclude_regex else None
        self._include_hidden = include_hidden
        self._depth = depth
        self._subscriptions: dict[str, object] = {}
        self._types: dict[str, str] = {}
        self._skipped: set[tuple[str, str]] = set()
        self._metadata_seen: set[tuple[str, str]] = set()
        self._closed = False
        self._metadata_sub = None
        #: messages sent before this time [ns] are counted in sent_before_count (a stop
        #: works off those, not the topics that go on publishing, like heartbeats)
        self.sent_before_ns = -1
        self.sent_before_count = 0
        for name, data in (metadata or {}).items():
            self.add_metadata(name, data)
        if metadata_topic:
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self._metadata_sub = node.create_subscription(
                String, metadata_topic, self._on_metadata, qos)
        self.poll_graph()
        self._timer = node.create_timer(poll_period, self.poll_graph)

    # -- what is recorded --------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, str]:
        """Topics subscribed so far and their types."""
        return dict(self._types)

    @property
    def message_count(self) -> int:
        return self.writer.message_count

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages recorded so far, by topic."""
        return self.writer.message_counts

    def poll_graph(self) -> None:
        """Subscribe to topics that have appeared since the last look (the timer calls it)."""
        if self._closed:
            return
        for name, types in self.node.get_topic_names_and_types():
            if name in self._subscriptions or not self._selected(name):
                continue
            if len(types) != 1:
                self._skip(name, f"it has {len(types)} types ({', '.join(types)})")
                continue
            publishers = self.node.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # only subscribers so far: nothing to record, QoS unknown
            self._subscribe(name, types[0], publishers)

    def _selected(self, name: str) -> bool:
        if name in self._exclude or (self._exclude_regex is not None
                                     and self._exclude_regex.search(name)):
            return False
        if self._wanted is not None and name in self._wanted:
            return True
        if self._regex is not None and not self._regex.search(name):
            return False
        if self._wanted is not None and self._regex is None:
            return False
        if not self._include_hidden:
            from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

            return not topic_or_service_is_hidden(name)
        return True

    def _skip(self, name: str, reason: str) -> None:
        if (name, reason) not in self._skipped:
            self._skipped.add((name, reason))
            self.node.get_logger().warning(f"not recording {name}: {reason}")

    def _subscribe(self, name: str, type_name: str, publishers) -> None:
        from grid_tuning.recording import qos as qos_yaml
        from grid_tuning.ros.msgtypes import UnknownMessageType, resolve_message_type

        try:  # a name another process chose: only an installed interface is imported
            msg_type = resolve_message_type(type_name)
        except (UnknownMessageType, ImportError, AttributeError) as exc:
            self._skip(name, f"type {type_name} cannot be imported ({exc})")
            return
        offered = [p.qos_profile for p in publishers]
        # Reliable topics: keep every sample received until the callback has taken it.
        qos = qos_yaml.subscription_qos(offered, self._depth)
        type_hash = str(publishers[0].topic_type_hash)
        if not type_hash.startswith("RIHS"):
            type_hash = None  # let the writer look it up in the type's .json
        self.writer.add_topic(name, type_name,
                              offered_qos_profiles=[qos_yaml.from_rclpy(q) for q in offered],
                              type_description_hash=type_hash)
        self._subscriptions[name] = self.node.create_subscription(
            msg_type, name, functools.partial(self._on_message, name), qos, raw=True)
        self._types[name] = type_name
        self.node.get_logger().info(f"recording {name} ({type_name})")

    def _on_message(self, topic: str, data: bytes, info) -> None:
        if self._closed:
            return
        received = info.get("received_timestamp") or time.time_ns()
        sent = info.get("source_timestamp") or received
        self.writer.write(topic, data, log_time_ns=received, publish_time_ns=sent,
                          sequence=info.get("publication_sequence_number") or 0)
        if sent <= self.sent_before_ns:
            self.sent_before_count += 1

    # -- metadata ------------------------------------------------------------------------------
    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write an MCAP metadata record now (the same record twice is written once)."""
        key = (name, json.dumps(dict(data), sort_keys=True))
        if key in self._metadata_seen:
            return
        self.writer.add_metadata(name, data)
        self._metadata_seen.add(key)

    def _on_metadata(self, msg) -> None:
        if self._closed:
            return
        try:
            for name, data in parse_metadata_message(msg.data).items():
                self.add_metadata(name, data)
        except (ValueError, TypeError) as exc:
            self.node.get_logger().error(f"ignoring experiment metadata: {exc}")

    # -- the end -------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop recording; finish the file if the recorder opened it. The file first, the
        ROS entities after: a process that crashes in the teardown still leaves a
        complete file."""
        if self._closed:
            return
        self._closed = True
        if self._owns_writer:
            self.writer.close()
        else:
            self.writer.flush()
        self.node.destroy_timer(self._timer)
        for sub in self._subscriptions.values():
            self.node.destroy_subscription(sub)
        if self._metadata_sub is not None:
            self.node.destroy_subscription(self._metadata_sub)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def parse_metadata_message(text: str) -> dict[str, dict[str, str]]:
    """The records in an ``experiment_metadata`` message: JSON ``{name: {key: value}}``.

    Values that are not strings are stored as their JSON text.
    """
    try:
        payload = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not JSON ({exc})") from None
    if not isinstance(payload, dict):
        raise ValueError("expected a JSON object {name: {key: value}}")
    records = {}
    for name, data in payload.items():
        if not isinstance(data, dict):
            raise ValueError(f"record {name!r} is not a JSON object")
        records[name] = {str(k): v if isinstance(v, str) else json.dumps(v)
                         for k, v in data.items()}
    return records


def metadata_message(records: Mapping[str, Mapping[str, object]]) -> str:
    """The JSON text of an ``experiment_metadata`` message carrying ``records``."""
    return json.dumps({name: dict(data) for name, data in records.items()}, sort_keys=True)
