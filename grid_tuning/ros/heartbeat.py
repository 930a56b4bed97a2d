"""Heartbeats: every node process of an experiment (plants, load nodes, the recorder) says
it is alive on a hidden topic, from its own executor, so that a node which hung (stopped,
deadlocked, starved) falls silent although its process and its DDS participant live on."""

from __future__ import annotations

#: Where the beats go (hidden: not recorded by default).
HEARTBEAT_TOPIC = "/_heartbeat"
#: Heartbeat period [s]: a node whose executor stops turning (hung, stopped) falls silent.
HEARTBEAT_PERIOD = 0.25


def heartbeat_qos(depth: int = 1):
    """Reliable: a beat dropped by a full shared-memory port (a starved reader) is
    repaired, so silence means the node, not the transport."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)


def start_heartbeat(node):
    """Publish ``std_msgs/Header`` on :data:`HEARTBEAT_TOPIC` every :data:`HEARTBEAT_PERIOD`
    from ``node``'s executor: ``frame_id`` the node's full name, ``stamp`` the wall time it
    started (the same in every beat of this process, another after a restart). Liveness
    from a timer of the node's own executor, not from the ROS graph: a node that hung and
    came back is heard again, and a dead one is silent at once (its name and endpoints can
    linger in the graph until the DDS lease expires, or not come back after a long stop)."""
    from std_msgs.msg import Header

    publisher = node.create_publisher(Header, HEARTBEAT_TOPIC, heartbeat_qos())
    beat = Header(stamp=node.get_clock().now().to_msg(),
                  frame_id=node.get_fully_qualified_name())
    publisher.publish(beat)
    return node.create_timer(HEARTBEAT_PERIOD, lambda: publisher.publish(beat))
