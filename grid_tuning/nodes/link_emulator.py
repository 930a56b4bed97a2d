"""A lab link in user space: one TAP device per host, joined by a switch that delays and
drops frames as ``tc netem delay D loss P`` on every host's egress would.

Where the kernel has ``sch_netem``, :class:`~grid_tuning.nodes.netns_lab.NetnsLab` puts
delay and loss on its veth bridge with ``tc``. This machine's kernel has no ``sch_netem``
("Specified qdisc kind is unknown"), so the lab can instead give each host a TAP device as
its ``eth0`` and run this switch on the other end of them: every Ethernet frame a host
sends is read here, dropped with probability P (a seeded draw per frame, as netem draws per
packet, after IP fragmentation) or written to its destination's TAP D later (one constant
delay keeps the frames in order, as netem's does). It is a learning switch: a frame goes
only to the port its destination address was last seen on; broadcast, multicast (DDS
discovery) and unknown destinations go to every other port.

Run as ``python -m grid_tuning.nodes.link_emulator --delay-ms D --loss-percent P --seed S
FD ...`` with the TAP file descriptors passed to it; on SIGTERM it prints what it did as
one JSON line (frames forwarded and dropped).
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import random
import selectors
import signal
import struct
import time
from collections import deque

#: <linux/if_tun.h>
TUNSETIFF = 0x400454CA
IFF_TAP = 0x0002
IFF_NO_PI = 0x1000


def open_tap(name: str) -> int:
    """A new TAP device ``name`` in this process's network namespace, and its file
    descriptor (the device lives while a descriptor is open; root needed)."""
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    try:
        fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TAP | IFF_NO_PI))
    except OSError:
        os.close(fd)
        raise
    return fd


def tap_unavailable() -> str | None:
    """Why TAP devices cannot be made here (None: they can)."""
    try:
        os.close(open_tap(f"gtprobe{os.getpid() % 100000}"))
    except OSError as exc:
        return f"a TAP device cannot be made here (/dev/net/tun): {exc}"
    return None


class Switch:
    """Frames between ``ports`` (TAP file descriptors), each delayed ``delay`` seconds and
    dropped with probability ``loss`` (a seeded draw per frame)."""

    def __init__(self, ports: list[int], delay: float, loss: float, seed: int = 0):
        self.ports = list(ports)
        self.delay = delay
        self.loss = loss
        self._draw = random.Random(seed).random
        self._port_of: dict[bytes, int] = {}
        self._pending: deque[tuple[float, int, bytes]] = deque()
        self.counts = {"frames": 0, "dropped": 0, "forwarded": 0, "write_failed": 0}

    def _receive(self, port: int) -> None:
        while True:
            try:
                frame = os.read(port, 65536)
            except BlockingIOError:
                return
            self.counts["frames"] += 1
            self._port_of[frame[6:12]] = port  # the source address is on this port
            if self._draw() < self.loss:
                self.counts["dropped"] += 1
            else:
                self._pending.append((time.monotonic() + self.delay, port, frame))

    def _deliver(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now:
            _, source, frame = self._pending.popleft()
            destination = self._port_of.get(frame[0:6])
            if frame[0] & 1 or destination is None:  # group address, or not seen yet
                targets = [p for p in self.ports if p != source]
            else:
                targets = [destination] if destination != source else []
            for port in targets:
                try:
                    os.write(port, frame)
                    self.counts["forwarded"] += 1
                except OSError:  # the host's device is down or gone: as a cut cable
                    self.counts["write_failed"] += 1

    def serve(self, stopped) -> None:
        """Switch frames until ``stopped()`` is true (checked at least every 0.2 s)."""
        with selectors.DefaultSelector() as selector:
            for port in self.ports:
                selector.register(port, selectors.EVENT_READ)
            while not stopped():
                now = time.monotonic()
                wait = min(0.2, self._pending[0][0] - now) if self._pending else 0.2
                for key, _ in selector.select(max(0.0, wait)):
                    try:
                        self._receive(key.fd)
                    except OSError:  # the host's device is gone (its namespace deleted)
                        selector.unregister(key.fd)
                        self.ports.remove(key.fd)
                self._deliver(time.monotonic())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="link_emulator", description=__doc__.splitlines()[0])
    parser.add_argument("--delay-ms", type=float, default=0.0)
    parser.add_argument("--loss-percent", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("fds", type=int, nargs="+", help="TAP file descriptors, one per host")
    args = parser.parse_args(argv)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    switch = Switch(args.fds, args.delay_ms / 1e3, args.loss_percent / 100, args.seed)
    print("ready", flush=True)
    switch.serve(lambda: bool(stop))
    print(json.dumps(switch.counts), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
