"""A recorder that crashes while ROS is torn down, after SIGTERM, still leaves a complete
file: the summary and footer are written before any ROS entity is destroyed.

Seen once in a clean-clone CI run: after `kill -9` of an experiment its recorder was told to
stop (SIGTERM), logged every message written, then died of SIGSEGV in libc while rclpy
tore down; the file lacked its summary and footer (what it held was readable only with
--recover). Here the crash is made on purpose: the node's ``destroy_node`` raises SIGSEGV.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from grid_tuning.recording import inspect_bag, read_messages

CRASHING_RECORDER = """
import os, signal, sys
from rclpy.node import Node
Node.destroy_node = lambda self: os.kill(os.getpid(), signal.SIGSEGV)
from grid_tuning.recording import recorder_node
sys.exit(recorder_node.main(sys.argv[1:]))
"""


def test_a_crash_in_the_teardown_leaves_a_complete_file(ros_domain_id, tmp_path):
    from std_msgs.msg import String

    from grid_tuning.ros.session import ros_session

    path = tmp_path / "crash.mcap"
    recorder = subprocess.Popen(
        [sys.executable, "-c", CRASHING_RECORDER, str(path), "--topics", "/probe"],
        env=dict(os.environ, ROS_DOMAIN_ID=str(ros_domain_id)), stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    try:
        with ros_session("probe", domain_id=ros_domain_id) as session:
            publisher = session.node.create_publisher(String, "/probe", 10)
            assert session.wait_for(lambda: publisher.get_subscription_count() > 0, 20.0)
            for i in range(5):
                publisher.publish(String(data=f"message {i}"))
                session.wait_for(lambda: False, 0.05)
            time.sleep(0.5)
        recorder.send_signal(signal.SIGTERM)
        output, _ = recorder.communicate(timeout=60)
    finally:
        if recorder.poll() is None:
            recorder.kill()
    assert recorder.returncode == -signal.SIGSEGV, output  # it did crash in the teardown
    info = inspect_bag(path)
    assert info.complete
    assert [m.data for _, _, _, m in read_messages(path)] == [f"message {i}" for i in range(5)]
