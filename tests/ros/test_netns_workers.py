"""Workers on other hosts: the tuner and two workers each in its own Linux network
namespace, joined by a bridge, addresses that exist only inside them (grid_tuning.nodes.netns_lab).

Discovery crosses the link by multicast (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET) and the data
by UDP only (FASTDDS_BUILTIN_TRANSPORTS=UDPv4: nothing through the shared memory the
namespaces share); the tuner's interface counters show the states really crossed. The objectives
must equal the in-process ones bit for bit (lock step), a worker killed in its namespace is
survived, and so is a link with 20 ms delay and 1 % loss (tc netem, or the lab's user-space
link where the kernel has no sch_netem).
"""

from __future__ import annotations

import pytest

from grid_tuning.nodes import netns_lab
from grid_tuning.ros.launch import ProcessGroup

REASON = netns_lab.unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

#: Bytes of one PlantStateBatch state of one run and step: 14 buses x 2 + 5 machines x 4
#: doubles; the tuner gathers one trace, so every state crosses the link to it.
STATE_BYTES = (14 * 2 + 5 * 4) * 8


@pytest.fixture
def lab(ros_domain_id, tmp_path):
    with netns_lab.NetnsLab(["tuner", "w0", "w1"]) as made:
        made.domain_id = ros_domain_id
        made.log_dir = str(tmp_path / "logs")
        yield made


def _workers(lab, plant_args=(), static_peers=False):
    nodes = (netns_lab.worker_nodes(lab, "w0", 0, plant_args)
             + netns_lab.worker_nodes(lab, "w1", 1, plant_args))
    return ProcessGroup(nodes, log_dir=lab.log_dir, env=lab.env(lab.domain_id, static_peers))


def _tuner(lab, *args, on_progress=None, static_peers=False) -> dict:
    return netns_lab.run_tuner(lab, lab.domain_id, *args, on_progress=on_progress,
                               timeout=120.0, static_peers=static_peers)


def _check_equal_in_process(result):
    runs = result["runs"]
    expected = netns_lab.in_process_objectives(runs, result["t_final"], result["dt"])
    assert [r["objective"] for r in runs] == expected
    assert len(set(expected)) == len(expected)  # not vacuous


@pytest.mark.parametrize("static_peers", [False, True], ids=["subnet", "static-peers"])
def test_the_runs_cross_the_link_and_equal_in_process(lab, static_peers):
    """Discovery by multicast over the link (SUBNET), or only by unicast to the listed
    hosts (LOCALHOST plus ROS_STATIC_PEERS: no multicast leaves a host)."""
    with _workers(lab, static_peers=static_peers):
        before = lab.bytes("tuner")[0]
        result = _tuner(lab, "--runs", "8", "--workers", "2", "--trace-bus", "1",
                        static_peers=static_peers)
        received = lab.bytes("tuner")[0] - before
    _check_equal_in_process(result)
    assert {r["worker"] for r in result["runs"]} == {"/worker_0/plant", "/worker_1/plant"}
    # every state of every run reached the tuner over its eth0 (not shared memory)
    states = result["traced_states"]
    assert states == 8 * (round(result["t_final"] / result["dt"]) + 1)
    assert received > states * STATE_BYTES


def test_a_worker_killed_in_its_namespace_is_survived(lab):
    # paced: 0.5 s a run, one run per sub-batch, so the kill lands mid-chunk
    with _workers(lab, ["-p", "step_period:=0.01", "-p", "batch_size:=1",
                        "-p", "steps_per_message:=1"]) as group:
        killed = []

        def kill_worker_0(_line):
            if not killed:
                group.kill("/worker_0/plant")
                killed.append(True)

        result = _tuner(lab, "--runs", "8", "--workers", "2", on_progress=kill_worker_0)
    assert killed
    _check_equal_in_process(result)
    repeated = {r["run_id"] for r in result["repeated"]}
    assert repeated and all("worker_0" in r["worker"] for r in result["repeated"])
    assert all(r["worker"] == "/worker_1/plant" for r in result["runs"]
               if r["run_id"] in repeated)


@pytest.mark.parametrize("link", ["bridge", "emulated"],
                         ids=["tc-netem", "user-space-link"])
def test_under_20_ms_delay_and_1_percent_loss(ros_domain_id, tmp_path, link):
    """Every frame any host sends is delayed 20 ms and lost with probability 1 %: by
    ``tc netem`` on the veth bridge where the kernel has it, and by the lab's user-space
    switch between TAP devices (which this machine's kernel, without sch_netem, needs)."""
    reason = netns_lab.link_unavailable(link, 20, 1)
    if reason is not None:
        pytest.skip(reason)
    with netns_lab.NetnsLab(["tuner", "w0", "w1"], link=link, delay_ms=20,
                            loss_percent=1) as lab:
        lab.domain_id, lab.log_dir = ros_domain_id, str(tmp_path / "logs")
        with _workers(lab):
            result = _tuner(lab, "--runs", "8", "--workers", "2", "--trace-bus", "1")
    _check_equal_in_process(result)
    assert result["traced_states"] == 8 * (round(result["t_final"] / result["dt"]) + 1)
    if link == "emulated":  # the loss was real: frames were dropped on the way
        assert lab.link_counts["dropped"] > 0
