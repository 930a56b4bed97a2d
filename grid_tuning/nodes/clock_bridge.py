"""``clock_bridge`` (node ``clock_bridge``): one worker's simulated time on ``/clock``.

A plant publishes its simulated time on its own ``clock`` topic, under its namespace
(``/worker_0/clock``), while rclpy's ``use_sim_time`` listens on ``/clock``. One node can
instead be remapped (``--ros-args -r /clock:=/worker_0/clock -p use_sim_time:=true``); this
bridge serves every node at once: it republishes each message of ``source`` on ``/clock``.
The plant's time restarts at 0 with every episode, so ``/clock`` jumps back then, as it
does when ``ros2 bag play --clock`` loops (rclpy's clocks accept such jumps).

    python -m grid_tuning.nodes.clock_bridge --ros-args -p source:=/worker_0/clock

``gridtune launch --clock-from WORKER`` starts it.
"""

from __future__ import annotations

from grid_tuning.nodes import common, node_parameters

try:
    from rclpy.node import Node
except ImportError:  # pragma: no cover
    Node = object

#: rclpy's use_sim_time subscribes here (rclpy.time_source.CLOCK_TOPIC).
GLOBAL_CLOCK = "/clock"


def worker_clock(worker: str) -> str:
    """The clock topic of a worker given as ``0``, ``worker_0`` or ``/worker_0``."""
    name = worker.strip().strip("/")
    if name.isdigit():
        name = f"worker_{int(name)}"
    return f"/{name}/{common.CLOCK_TOPIC}"


class ClockBridge(Node):
    def __init__(self, **kwargs):
        super().__init__("clock_bridge", **kwargs)
        from rcl_interfaces.msg import ParameterType
        from rosgraph_msgs.msg import Clock

        self.declare_parameter("source", worker_clock("0"), node_parameters.descriptor(
            "the clock topic republished on /clock, e.g. /worker_0/clock",
            ParameterType.PARAMETER_STRING, read_only=True))
        source = self.get_parameter("source").value
        publisher = self.create_publisher(Clock, GLOBAL_CLOCK, 10)
        self.create_subscription(Clock, source, publisher.publish, 10)
        self.get_logger().info(f"clock_bridge ready: {source} -> {GLOBAL_CLOCK}")


def main(argv: list[str] | None = None) -> int:
    return common.run_node(ClockBridge, argv)


if __name__ == "__main__":
    raise SystemExit(main())
