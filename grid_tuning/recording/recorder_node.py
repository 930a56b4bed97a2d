"""The recorder as its own process: node ``recorder``, writing one MCAP file.

    python -m grid_tuning.recording.recorder_node (FILE.mcap | -o DIR) [--all | --topics T ...]
        [-e REGEX] [--exclude T ...] [--exclude-regex REGEX] [--include-hidden]
        [--metadata NAME=JSON] [--ros-args ...]

``-o DIR`` writes a rosbag2 bag directory (``DIR/DIR_0.mcap`` and, at the end,
``DIR/metadata.yaml``) that ``ros2 bag info`` and ``ros2 bag play`` read.

SIGINT and SIGTERM end the recording properly: the messages already received are taken
and written, then the ``rosbag2`` record, summary and footer. After SIGKILL the file lacks
the summary; what was flushed (all but about the last second) is still readable with
``recover=True`` / ``--recover``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path

from grid_tuning.recording.writer import BagWriter
from grid_tuning.ros.argtypes import bounded, seconds
from grid_tuning.ros.rosenv import prepare_ros_environment

NODE_NAME = "recorder"


def add_record_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``record`` (shared by ``gridtune record`` and this module's main)."""
    parser.add_argument("output", metavar="FILE.mcap", nargs="?", default=None,
                        help="MCAP file to write (default rosbag2_<date>-<time>.mcap, a new "
                        "name each second, as ros2 bag record names its bags), or -o DIR")
    parser.add_argument("-o", "--output", dest="output_dir", metavar="DIR", default=None,
                        help="write a rosbag2 bag directory DIR (DIR/DIR_0.mcap and "
                             "DIR/metadata.yaml), as ros2 bag record -o does")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--topics", nargs="+", metavar="T", help="record only these topics")
    which.add_argument("--all", action="store_true",
                       help="record every topic discovered (the default)")
    parser.add_argument("-e", "--regex", default=None, metavar="REGEX",
                        help="record the topics matching REGEX (re.search, as rosbag2), with "
                             "--topics besides those; --all overrides it")
    parser.add_argument("--exclude", nargs="+", default=[], metavar="T",
                        help="topics never to record")
    parser.add_argument("--exclude-regex", default=None, metavar="REGEX",
                        help="never record the topics matching REGEX")
    parser.add_argument("--include-hidden", action="store_true",
                        help="also record hidden topics (a name token starting with _)")
    parser.add_argument("--metadata", action="append", default=[], metavar="NAME=JSON",
                        help="a metadata record, e.g. plan='{\"runs\": \"128\"}' (repeatable)")
    parser.add_argument("--no-metadata-topic", action="store_true",
                        help="do not take metadata from the experiment_metadata topic")
    parser.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none",
                        help="chunk compression (default none, like rosbag2)")
    parser.add_argument("--chunk-size", type=bounded(int, 1024, 2**31), default=256 * 1024,
                        metavar="BYTES", help="chunk size in bytes, at least 1 KiB (default "
                        "256 KiB)")
    parser.add_argument("--flush-interval", type=seconds, default=1.0, metavar="S",
                        help="longest time a message waits before reaching the disk (default "
                        "1 s)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing file")


def parse_metadata_options(items: list[str]) -> dict[str, dict[str, str]]:
    """The ``--metadata NAME=JSON`` records, checked before any file is created."""
    from grid_tuning.recording.recorder import parse_metadata_message
    from grid_tuning.recording.writer import ROSBAG2_METADATA_NAME

    records: dict[str, dict[str, str]] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--metadata {item!r}: expected NAME=JSON")
        if name == ROSBAG2_METADATA_NAME:
            raise ValueError(f"--metadata {name}=...: the name {name!r} is the bag's own "
                             "record (written when the recording ends); choose another name")
        try:
            records.update(parse_metadata_message(json.dumps({name: json.loads(text)})))
        except ValueError as exc:
            raise ValueError(f"--metadata {item!r}: {exc}") from None
    return records


def run_recorder(
    output: str | Path | BagWriter,
    *,
    topics: list[str] | None = None,
    exclude: list[str] = (),
    include_hidden: bool = False,
    metadata: dict[str, dict[str, str]] | None = None,
    metadata_topic: bool = True,
    writer_options: dict | None = None,
    regex: str | None = None,
    exclude_regex: str | None = None,
    ros_args: list[str] | None = None,
    domain_id: int | None = None,
    stop: threading.Event | None = None,
) -> int:
    """Record until SIGINT/SIGTERM (or ``stop`` is set); return the exit status.

    ``output``: a path (the recorder makes and finishes the file, with ``writer_options``)
    or an open :class:`BagWriter`, finished here too (closing it again is a no-op). Either
    is finished before ROS is torn down: a recorder process that crashed in rclpy's
    teardown (a SIGSEGV in libc, seen once after SIGTERM) had written every message but
    not the summary and footer."""
    prepare_ros_environment()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from grid_tuning.recording.recorder import METADATA_TOPIC, Recorder
    from grid_tuning.ros.heartbeat import start_heartbeat

    stop = stop or threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, lambda *_: stop.set())
    context = rclpy.Context()
    # Only the --ros-args given: rcl would take an argument like a:=b in sys.argv for a remap.
    rclpy.init(args=ros_args if ros_args is not None else [], context=context,
               domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        # rosout off: the recorder's own log lines would otherwise land in the recording.
        node = rclpy.create_node(NODE_NAME, context=context, enable_rosout=False)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        recorder = Recorder(node, output, topics=topics, exclude=exclude,
                            include_hidden=include_hidden,
                            metadata_topic=METADATA_TOPIC if metadata_topic else None,
                            metadata=metadata, writer_options=writer_options, regex=regex,
                            exclude_regex=exclude_regex)
        # alive from its executor, as the experiment's other nodes are: a recorder that
        # hangs falls silent, and the experiment replaces it (nodes/recording_keeper.py)
        start_heartbeat(node)
        path = getattr(output, "path", output)
        node.get_logger().info(f"recording to {path}")
        try:
            while not stop.is_set() and context.ok():
                executor.spin_once(timeout_sec=0.1)
            _drain(executor, recorder)
        finally:
            recorder.close()
            if isinstance(output, BagWriter):
                output.close()
            node.get_logger().info(f"wrote {recorder.message_count} messages on "
                                   f"{len(recorder.topics)} topics to {path}")
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return 0


def _drain(executor, recorder, limit: float = 60.0, quiet: float = 0.5) -> None:
    """Take the messages sent before the stop request, until none of them came for
    ``quiet`` seconds. A recorder starved of CPU can be seconds behind its DDS readers, so
    the backlog is worked off (up to ``limit`` seconds), not cut at a fixed time; topics
    that go on publishing (clocks, heartbeats with --include-hidden) do not keep it alive,
    and a sample sent before the stop but repaired late (a retransmission) still counts."""
    recorder.sent_before_ns = time.time_ns()
    end = time.monotonic() + limit
    quiet_since = time.monotonic()
    count = recorder.sent_before_count
    while time.monotonic() < end and time.monotonic() - quiet_since < quiet:
        executor.spin_once(timeout_sec=0.02)
        if recorder.sent_before_count != count:
            count = recorder.sent_before_count
            quiet_since = time.monotonic()


def main(argv: list[str] | None = None) -> int:
    from rclpy.utilities import remove_ros_args

    from grid_tuning.ros.lifeline import exit_with_parent

    exit_with_parent()  # started by an experiment: end with it (and finish the file)
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog="python -m grid_tuning.recording.recorder_node",
                                     description="Record ROS topics into an MCAP file.")
    add_record_arguments(parser)
    args = parser.parse_args(remove_ros_args(argv))
    import rclpy  # noqa: F401 - loaded while the launcher watches the domain, then the gate

    from grid_tuning.recording.recorder import Recorder  # noqa: F401
    from grid_tuning.ros.start_gate import wait_at_gate

    wait_at_gate()  # no file, no ROS presence before the launcher says so
    return run_from_args(args, ros_args=argv, prog="recorder")


def _destination(args: argparse.Namespace) -> tuple[Path, Path | None]:
    """``(MCAP path, bag directory or None)`` of the arguments; ValueError if unusable."""
    from grid_tuning.recording.bag_directory import storage_file

    if args.output_dir is not None:
        if args.output is not None:
            raise ValueError(f"give either FILE.mcap ({args.output}) or -o DIR "
                             f"({args.output_dir}), not both")
        directory = Path(args.output_dir)
        if directory.exists():
            raise ValueError(f"-o {directory}: exists (rosbag2 refuses an existing bag "
                             "directory too); choose another name")
        if not directory.parent.is_dir():
            raise ValueError(f"-o {directory}: {directory.parent} is no directory")
        return storage_file(directory), directory
    output = Path(args.output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S.mcap"))
    if output.exists() and not args.overwrite:
        raise ValueError(f"{output} exists (give another name, or --overwrite to replace it)")
    if output.is_dir() or not output.parent.is_dir():
        what = "is a directory" if output.is_dir() else f"{output.parent} is no directory"
        raise ValueError(f"{output}: {what}")
    return output, None


def run_from_args(args: argparse.Namespace, *, ros_args: list[str] | None, prog: str,
                  domain_id: int | None = None) -> int:
    from grid_tuning.errors import UsageError
    from grid_tuning.recording.playback import compile_pattern

    try:
        metadata = parse_metadata_options(args.metadata)
        compile_pattern("--regex", args.regex)
        compile_pattern("--exclude-regex", args.exclude_regex)
        output, directory = _destination(args)
    except (ValueError, UsageError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:  # created first: a file that cannot be written is said before any ROS work
        if directory is not None:
            directory.mkdir()
        writer = BagWriter(output, compression=args.compression, chunk_size=args.chunk_size,
                           flush_interval=args.flush_interval, overwrite=args.overwrite,
                           metadata_directory=directory)
    except OSError as exc:  # /proc, a read-only or full file system, ...
        if directory is not None and directory.is_dir() and not any(directory.iterdir()):
            directory.rmdir()  # nothing was written: leave nothing behind
        print(f"{prog}: error: {directory or output}: cannot be written "
              f"({exc.strerror or exc})", file=sys.stderr)
        return 2
    try:
        return run_recorder(
            writer, topics=args.topics, exclude=args.exclude,
            include_hidden=args.include_hidden, metadata=metadata,
            metadata_topic=not args.no_metadata_topic, ros_args=ros_args, domain_id=domain_id,
            regex=None if args.all else args.regex, exclude_regex=args.exclude_regex)
    finally:
        writer.close()


if __name__ == "__main__":
    sys.exit(main())
