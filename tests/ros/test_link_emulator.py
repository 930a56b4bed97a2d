"""The lab's user-space link (grid_tuning.nodes.link_emulator) delays and drops what crosses
it as ``tc netem delay D loss P`` on each host would: a round trip crosses it twice, so it
takes at least 2 D; of N datagrams sent one way, the number that arrive is binomial(N, 1 - P).
Plain UDP sockets between two network namespaces, no ROS."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys

import pytest

from grid_tuning.nodes import netns_lab

REASON = netns_lab.link_unavailable("emulated")
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

PORT = 47000
#: Runs in a host: "echo" answers every datagram; "count" prints how many arrived within
#: its listening time (both print "ready" once bound); "ping N" prints N round-trip times
#: [s], one datagram at a time; "send N" sends N datagrams 1 ms apart.
HOST_PROGRAM = f"""
import json, socket, sys, time
role, peer, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
if role in ("echo", "count"):
    s.bind(("", {PORT}))
    print("ready", flush=True)
    s.settimeout(3.0)
    got = 0
    try:
        while True:
            data, source = s.recvfrom(2048)
            got += 1
            if role == "echo":
                s.sendto(data, source)
    except TimeoutError:
        print(got)
elif role == "ping":
    s.settimeout(2.0)
    rtts = []
    for i in range(n):
        start = time.monotonic()
        s.sendto(b"%d" % i, (peer, {PORT}))
        s.recvfrom(2048)
        rtts.append(time.monotonic() - start)
    print(json.dumps(rtts))
else:
    for i in range(n):
        s.sendto(b"x" * 200, (peer, {PORT}))
        time.sleep(0.001)
"""


def _on(lab, host, *args):
    process = subprocess.Popen([*lab.prefix(host), sys.executable, "-c", HOST_PROGRAM, *args],
                               stdout=subprocess.PIPE, text=True)
    if args[0] in ("echo", "count"):
        assert process.stdout.readline().strip() == "ready"
    return process


def _known_neighbours(lab):
    """Permanent neighbour entries, so address resolution (whose frames the link may drop
    too) plays no part in what is counted."""
    macs = {}
    for host in lab.hosts:
        out = subprocess.run(["ip", "-n", lab.namespaces[host], "-j", "link", "show", "eth0"],
                             check=True, capture_output=True, text=True).stdout
        macs[host] = json.loads(out)[0]["address"]
    for host in lab.hosts:
        for other in lab.hosts:
            if other != host:
                subprocess.run(["ip", "-n", lab.namespaces[host], "neigh", "replace",
                                lab.addresses[other], "lladdr", macs[other], "dev", "eth0",
                                "nud", "permanent"], check=True, capture_output=True)


def _round_trips(lab, n=20):
    echo = _on(lab, "b", "echo", "", "0")
    ping = _on(lab, "a", "ping", lab.addresses["b"], str(n))
    rtts = json.loads(ping.communicate(timeout=60)[0])
    echo.communicate(timeout=10)
    return rtts


def test_a_round_trip_crosses_the_delay_twice():
    with netns_lab.NetnsLab(["a", "b"], link="emulated", delay_ms=20) as lab:
        _known_neighbours(lab)
        rtts = _round_trips(lab)
    assert min(rtts) >= 0.040
    # the delay once per crossing, not more (twice would make every round trip >= 80 ms);
    # the margin is the switch's and the hosts' scheduling on a busy machine
    assert statistics.median(rtts) < 0.070


def test_without_delay_the_link_is_quick():
    with netns_lab.NetnsLab(["a", "b"], link="emulated") as lab:
        _known_neighbours(lab)
        rtts = _round_trips(lab)
    assert statistics.median(rtts) < 0.010


def test_the_datagrams_that_arrive_are_binomial():
    sent, loss = 1000, 0.20
    with netns_lab.NetnsLab(["a", "b"], link="emulated", loss_percent=100 * loss,
                            seed=7) as lab:
        _known_neighbours(lab)
        counter = _on(lab, "b", "count", "", "0")
        _on(lab, "a", "send", lab.addresses["b"], str(sent)).communicate(timeout=60)
        arrived = int(counter.communicate(timeout=10)[0])
    expected = sent * (1 - loss)
    sd = (sent * loss * (1 - loss)) ** 0.5  # 12.6 datagrams
    assert abs(arrived - expected) < 5 * sd
    counts = lab.link_counts
    assert counts["frames"] >= sent and counts["dropped"] >= sent - arrived
