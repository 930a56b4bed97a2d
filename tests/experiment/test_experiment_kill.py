"""``kill -9`` of ``gridtune experiment``: its node processes end with it, and the next
experiment in the same ROS domain runs as if nothing had happened; an experiment whose
worker namespaces are taken refuses to start, naming the nodes.

The orphans of a killed experiment kept serving its action servers in the domain, so the
next experiment there had duplicate action servers and duplicated objectives in its log.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import psutil
import pytest
from fault_drills import OVERRIDES, REPO, comparable, reference

from grid_tuning.experiment.results_json import read_results_json
from grid_tuning.recording import inspect_bag
from grid_tuning.ros.launch import ProcessGroup, worker_processes
from grid_tuning.ros.rosenv import prepare_ros_environment


def experiment(out, domain: int) -> subprocess.Popen:
    env = dict(prepare_ros_environment(dict(os.environ)), ROS_DOMAIN_ID=str(domain))
    sets = [arg for key, value in OVERRIDES.items() for arg in ("--set", f"{key}={value}")]
    return subprocess.Popen([sys.executable, "-m", "grid_tuning.cli", "experiment", "--quick",
                             "--no-progress", "--out", str(out), *sets], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_for_line(process: subprocess.Popen, text: str, timeout: float = 120.0) -> list[str]:
    """Lines of ``process``'s output up to the first holding ``text``."""
    lines: list[str] = []
    found = threading.Event()

    def read():
        for line in process.stdout:
            lines.append(line)
            if text in line:
                found.set()
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert found.wait(timeout), "".join(lines)
    return lines


@pytest.fixture(scope="module")
def unfaulted(tmp_path_factory):
    return reference(tmp_path_factory.mktemp("reference"))


def test_kill_9_leaves_no_node_and_the_next_experiment_runs(unfaulted, tmp_path,
                                                             ros_domain_id):
    first = experiment(tmp_path / "killed", ros_domain_id)
    try:
        wait_for_line(first, "response_surface: ")  # its first milestone: mid-phase
        children = psutil.Process(first.pid).children(recursive=True)
        assert len(children) >= 5  # two plants, two load nodes, the recorder
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=10)
    finally:
        if first.poll() is None:
            first.kill()
    _, alive = psutil.wait_procs(children, timeout=15)
    assert not alive, f"still running after the experiment's kill -9: {alive}"
    # the recorder was told to stop (SIGTERM), not killed: what it had is a complete file
    assert inspect_bag(tmp_path / "killed" / "experiment.mcap").complete
    second = experiment(tmp_path / "next", ros_domain_id)
    out, _ = second.communicate(timeout=300)
    assert second.returncode == 0, out
    assert comparable(read_results_json(tmp_path / "next" / "results.json")) == unfaulted
    info = inspect_bag(tmp_path / "next" / "experiment.mcap")
    objectives = sum(t.message_count for t in info.topics if t.name.endswith("run_objective"))
    runs = read_results_json(tmp_path / "next" / "results.json")["runtime"]["runs"]
    assert objectives == sum(len(phase) for phase in runs.values())  # each run once: no
    # orphan served this experiment


def test_taken_worker_namespaces_are_refused_naming_the_nodes(tmp_path, ros_domain_id):
    """... and the stranger's nodes never see one of ours: the experiment's processes wait
    at their start gate while it watches the domain (a node of ours beating under a
    stranger's name would make a running experiment there stop, or take its runs)."""
    from std_msgs.msg import Header

    from grid_tuning.ros.heartbeat import HEARTBEAT_TOPIC, heartbeat_qos
    from grid_tuning.ros.session import ros_session

    stray = ProcessGroup(worker_processes(1), env={"ROS_DOMAIN_ID": str(ros_domain_id)})
    stamps: dict[str, set] = {}
    with stray, ros_session("_stray_watch", domain_id=ros_domain_id) as session:
        session.node.create_subscription(
            Header, HEARTBEAT_TOPIC, lambda beat: stamps.setdefault(beat.frame_id, set()).add(
                (beat.stamp.sec, beat.stamp.nanosec)), heartbeat_qos(256))
        # up and announced (a fixed sleep was too short on a loaded machine: the
        # experiment then rightly found the namespaces free, and refused them later)
        assert session.wait_for(lambda: {("plant", "/worker_0"), ("load", "/worker_0")}
                                <= set(session.node.get_node_names_and_namespaces()),
                                60.0), "the stray worker did not come up"
        run = experiment(tmp_path / "out", ros_domain_id)
        finished = threading.Event()
        threading.Thread(target=lambda: (run.wait(), finished.set()), daemon=True).start()
        assert session.wait_for(finished.is_set, 120.0)
        session.wait_for(lambda: False, 1.0)  # beats of anything ours still in flight
        out = run.stdout.read()
    assert run.returncode == 2, out
    assert "worker namespaces of this experiment are already taken" in out
    assert "/worker_0/load" in out and "/worker_0/plant" in out
    assert "node processes" not in out  # nothing was started
    assert not (tmp_path / "out" / "experiment.mcap").exists()
    # only the stranger's processes beat in the domain: one stamp per name, no worker_1
    assert {name: len(s) for name, s in stamps.items()} == {"/worker_0/plant": 1,
                                                            "/worker_0/load": 1}
