"""MCAP recording and replay, written the way rosbag2's MCAP storage plugin writes.

Pure (no rclpy): :class:`BagWriter`, :func:`inspect_bag`, :func:`read_messages`,
:func:`iter_raw_messages`, :class:`BagError`. ROS side (rclpy imported on first use):
:class:`Recorder` (in-process, on a node you spin), :func:`replay_bag`, and the node
``python -m grid_tuning.recording.recorder_node``. Command line: :mod:`grid_tuning.cli.recording`.
"""

from grid_tuning.recording.bag_info import BagError, BagInfo, RawMessage, TopicInfo
from grid_tuning.recording.reader import inspect_bag, iter_raw_messages, read_messages
from grid_tuning.recording.writer import BagWriter

__all__ = ["BagError", "BagInfo", "BagWriter", "RawMessage", "Recorder", "TopicInfo",
           "inspect_bag", "iter_raw_messages", "read_messages", "replay_bag"]


def __getattr__(name):
    if name == "Recorder":
        from grid_tuning.recording.recorder import Recorder

        return Recorder
    if name == "replay_bag":
        from grid_tuning.recording.player import replay_bag

        return replay_bag
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
