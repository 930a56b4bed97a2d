"""Reading recorded MCAP files: what ``ros2 bag info`` shows, messages, and recovery.

A finished file (summary and footer present) is read through its summary and chunk indexes
with the ``mcap`` library. A file without footer (the recorder was killed) or with a damaged
record raises :class:`BagError`, which says what is wrong and how much could still be read;
with ``recover=True`` the readers instead scan the file record by record (:mod:`.mcap_scan`)
and return every message of every intact chunk before the damage (in log time order).
What a file holds is described by :mod:`.bag_info`.

No rclpy here: decoding uses ``mcap_ros2`` (which needs only the schema text in the file).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

from mcap.reader import make_reader

from grid_tuning.recording.bag_info import (
    BagError,
    BagInfo,
    RawMessage,
    ros_distro,
    topic_infos,
)
from grid_tuning.recording.mcap_scan import Scan, footer_ok, scan_file


def _check_path(path) -> Path:
    """The MCAP file to read: ``path``, or the one of a rosbag2 bag directory."""
    from grid_tuning.recording.bag_directory import BagDirectoryError, resolve_bag_file

    path = Path(path)
    if not path.exists():
        raise BagError(path, "no such file")
    if path.is_dir():
        try:
            return resolve_bag_file(path)
        except BagDirectoryError as exc:
            raise BagError(path, str(exc).removeprefix(f"{path}: ")) from None
    return path


def inspect_bag(path, *, recover: bool = False, verify: bool = True) -> BagInfo:
    """What ``ros2 bag info`` shows for ``path``, plus all MCAP metadata records.

    A finished file is described from its summary; with ``verify`` (the default) every
    record is also read and every chunk's CRC checked first (about 0.1 s per 10 MB). An
    unfinished or damaged file raises :class:`BagError`, unless ``recover`` is true: then the
    description covers what can still be read (``complete`` False, ``problem`` says what is
    wrong).
    """
    path = _check_path(path)
    if footer_ok(path):
        if verify:
            scan = scan_file(path, keep_messages=False)
            if scan.problem:
                if not recover:
                    raise scan.error()
                return _info_from_scan(path, scan)
        try:
            return _inspect_summary(path)
        except BagError:
            if not recover:
                raise
        except Exception as exc:  # noqa: BLE001 - a summary that does not parse is damage
            if not recover:
                raise scan_file(path, keep_messages=False).error(
                    f"corrupt: the summary cannot be read ({type(exc).__name__}: {exc})"
                ) from None
    scan = scan_file(path, keep_messages=False)
    if scan.problem and not recover:
        raise scan.error()
    return _info_from_scan(path, scan)


def _info_from_scan(path: Path, scan: Scan) -> BagInfo:
    if scan.header is None:
        raise scan.error()
    return BagInfo(
        path=str(path), size_bytes=scan.size, complete=scan.footer and not scan.problem,
        problem=scan.problem, profile=scan.header.profile, library=scan.header.library,
        storage_identifier="mcap", ros_distro=ros_distro(scan.metadata),
        message_count=scan.message_count, start_ns=scan.start_ns, end_ns=scan.end_ns,
        chunk_count=scan.chunk_count, compression=",".join(sorted(scan.compressions)) or "none",
        topics=topic_infos(scan.schemas, scan.channels, scan.channel_counts),
        metadata=scan.metadata)


def _inspect_summary(path: Path) -> BagInfo:
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise scan_file(path, keep_messages=False).error(
                "the file has a footer but no summary statistics")
        stats = summary.statistics
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    count = stats.message_count
    compressions = sorted({c.compression or "none" for c in summary.chunk_indexes})
    return BagInfo(
        path=str(path), size_bytes=path.stat().st_size, complete=True, problem="",
        profile=header.profile, library=header.library, storage_identifier="mcap",
        ros_distro=ros_distro(metadata), message_count=count,
        start_ns=stats.message_start_time if count else None,
        end_ns=stats.message_end_time if count else None,
        chunk_count=stats.chunk_count, compression=",".join(compressions) or "none",
        topics=topic_infos(summary.schemas, summary.channels, stats.channel_message_counts),
        metadata=metadata)


def _normalize_topics(topics: Iterable[str] | str | None) -> set[str] | None:
    if topics is None:
        return None
    if isinstance(topics, str):
        topics = [topics]
    return {t if t.startswith("/") else "/" + t for t in topics}


#: Read orders, as rosbag2's ``ReadOrder``: ``log_time`` (the receive time, what ``ros2 bag
#: play`` paces by) or ``file`` (the order the recorder wrote: per publisher, the order it
#: published). The log time is the DDS receive time, not the publication order: a sample
#: repaired by a retransmission is received after later ones, so it is no order for data
#: within a run.
READ_ORDERS = ("log_time", "file")


def iter_raw_messages(path, topics: Iterable[str] | None = None, *,
                      recover: bool = False, order: str = "log_time") -> Iterator[RawMessage]:
    """Every recorded message (CDR bytes as stored) in ``order`` (:data:`READ_ORDERS`).

    Raises :class:`BagError` for an unfinished or damaged file unless ``recover``.
    """
    for schema, channel, message in _iter_records(path, topics, recover=recover, order=order):
        yield RawMessage(channel.topic, schema.name if schema else "", message.log_time,
                         message.publish_time, message.sequence, bytes(message.data))


def _iter_records(path, topics, *, recover: bool, order: str = "log_time"):
    if order not in READ_ORDERS:
        raise ValueError(f"order must be one of {', '.join(READ_ORDERS)}, not {order!r}")
    path = _check_path(path)
    wanted = _normalize_topics(topics)
    if not recover and footer_ok(path):
        try:
            yield from _iter_indexed(path, wanted, log_time_order=order == "log_time")
            return
        except _DamagedWhileReading as damage:
            raise scan_file(path, keep_messages=False).error(damage.problem) from None
    # Recovering (or no footer): one pass over the records, keeping every intact chunk.
    scan = scan_file(path, keep_messages=True)
    if scan.problem and not recover:
        raise scan.error()
    messages = scan.messages  # file order
    if order == "log_time":
        messages = sorted(messages, key=lambda m: m.log_time)  # stable: file order on ties
    for message in messages:
        channel = scan.channels[message.channel_id]
        if wanted is not None and channel.topic not in wanted:
            continue
        yield scan.schemas.get(channel.schema_id), channel, message


class _DamagedWhileReading(Exception):
    def __init__(self, problem: str):
        super().__init__(problem)
        self.problem = problem


def _iter_indexed(path: Path, wanted: set[str] | None, log_time_order: bool = True):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        iterator = reader.iter_messages(topics=sorted(wanted) if wanted is not None else None,
                                        log_time_order=log_time_order)
        while True:
            try:
                item = next(iterator)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001 - any failure inside the data is damage
                raise _DamagedWhileReading(
                    f"corrupt: reading the messages failed ({type(exc).__name__}: {exc})"
                ) from None
            yield item


def topic_sizes(path, *, recover: bool = False) -> dict[str, int]:
    """Bytes of serialized message data per topic (rosbag2's "size contribution")."""
    sizes: dict[str, int] = {}
    for _, channel, message in _iter_records(path, None, recover=recover):
        sizes[channel.topic] = sizes.get(channel.topic, 0) + len(message.data)
    return sizes


def read_messages(path, topics: Iterable[str] | None = None, *, recover: bool = False,
                  order: str = "log_time") -> Iterator[tuple[str, str, int, object]]:
    """``(topic, type_name, log_time_ns, message)`` for each message, in ``order``
    (:data:`READ_ORDERS`: log time by default, or as written).

    Messages are decoded by ``mcap_ros2`` from the schema stored in the file (fields as
    attributes, like the generated classes). Raises :class:`BagError` for an unfinished or
    damaged file unless ``recover`` (then: every message before the damage).
    """
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    for schema, channel, message in _iter_records(path, topics, recover=recover, order=order):
        decoder = factory.decoder_for(channel.message_encoding, schema)
        if decoder is None:
            raise BagError(path, f"topic {channel.topic}: cannot decode messages with encoding "
                                 f"{channel.message_encoding!r} and schema encoding "
                                 f"{schema.encoding if schema else 'none'!r}")
        yield channel.topic, schema.name, message.log_time, decoder(message.data)
