"""Hosts on one machine: Linux network namespaces joined by a bridge (root needed).

:class:`NetnsLab` makes one namespace per host, each with a veth interface ``eth0`` on a
bridge in a hub namespace and an address of 10.231.0.0/24 that exists only inside the lab,
so processes in two hosts talk only over that link, as two machines on a LAN would: DDS
discovery by multicast over the link (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``) and data
over UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: nothing can take the shared memory the
namespaces share; with the default transports the data crossed the link all the same). The
interfaces' byte counters prove what crossed. Delay and loss go on the link with ``tc netem``
where the kernel has it, or (``link="emulated"``) the hosts' ``eth0`` are TAP devices joined
by a switch in user space that delays and drops frames the same way
(:mod:`grid_tuning.nodes.link_emulator`).

``python -m grid_tuning.nodes.netns_lab tuner ...`` is the tuner side of a lab run: it
dispatches the quick plan's screening runs to the workers it hears and prints their
outcomes as JSON (progress lines before it, one per finished run).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

SUBNET = "10.231.0"
#: The environment of every ROS process in the lab (besides ROS_DOMAIN_ID).
LAB_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def unavailable() -> str | None:
    """Why a lab cannot be made here (None: it can)."""
    if os.geteuid() != 0:
        return "network namespaces need root (CI runs as root)"
    probe = f"gtprobe{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        return f"`ip netns add` failed: {detail.strip()}"
    _ip("netns", "del", probe)
    return None


def _netem(namespace: str, delay_ms: float, loss_percent: float) -> subprocess.CompletedProcess:
    """``tc netem`` delay and loss on everything ``namespace``'s eth0 sends."""
    return subprocess.run(["ip", "netns", "exec", namespace, "tc", "qdisc", "replace", "dev",
                           "eth0", "root", "netem", "delay", f"{delay_ms:g}ms", "loss",
                           f"{loss_percent:g}%"], capture_output=True, text=True)


def netem_unavailable() -> str | None:
    """Why ``tc netem`` cannot be used here (None: it can), e.g. a kernel without
    sch_netem."""
    reason = unavailable()
    if reason is not None:
        return reason
    probe = f"gtprobe{os.getpid()}"
    _ip("netns", "add", probe)
    try:
        _ip("-n", probe, "link", "add", "eth0", "type", "veth", "peer", "name", "p0")
        done = _netem(probe, 1, 0)
        if done.returncode != 0:
            return f"tc netem is not available here: {done.stderr.strip()}"
        return None
    except (OSError, subprocess.CalledProcessError) as exc:
        return f"tc netem is not available here: {exc}"
    finally:
        subprocess.run(["ip", "netns", "del", probe], capture_output=True)


#: The kinds of link a lab can have: the kernel's (veth pairs on a bridge, ``tc netem`` for
#: delay and loss) or a user-space switch between TAP devices (delay and loss in the switch).
LINKS = ("bridge", "emulated")


def link_unavailable(link: str, delay_ms: float = 0.0, loss_percent: float = 0.0) -> str | None:
    """Why a lab with that link (and delay or loss) cannot be made here (None: it can)."""
    reason = unavailable()
    if reason is None and link == "emulated":
        from grid_tuning.nodes.link_emulator import tap_unavailable

        reason = tap_unavailable()
    elif reason is None and (delay_ms or loss_percent):
        reason = netem_unavailable()
    return reason


class NetnsLab:
    """``NetnsLab(["tuner", "w0", "w1"])``: a context manager; the namespaces exist between
    enter and exit. Host ``i`` has address ``10.231.0.<i + 1>``. Every frame a host sends
    is delayed ``delay_ms`` and lost with probability ``loss_percent`` / 100, on the
    kernel's link by ``tc netem`` or on the ``"emulated"`` link by its switch."""

    def __init__(self, hosts: list[str], link: str = "bridge", delay_ms: float = 0.0,
                 loss_percent: float = 0.0, seed: int = 0):
        if link not in LINKS:
            raise ValueError(f"link {link!r}: one of {', '.join(LINKS)}")
        tag = f"gt{os.getpid() % 100000}"
        self.hosts = list(hosts)
        self.link, self.delay_ms, self.loss_percent, self.seed = link, delay_ms, loss_percent, seed
        self.namespaces = {host: f"{tag}-{host}" for host in hosts}
        self.hub = f"{tag}-hub"
        self._tag = tag
        self.addresses = {host: f"{SUBNET}.{i + 1}" for i, host in enumerate(hosts)}
        self._made: list[str] = []
        self._switch: subprocess.Popen | None = None
        #: What the emulated link's switch did (frames, dropped, forwarded), after exit.
        self.link_counts: dict[str, int] = {}

    def __enter__(self) -> NetnsLab:
        try:
            self._create()
        except BaseException:
            self.destroy()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.destroy()

    def _create(self) -> None:
        if self.link == "emulated":
            self._create_emulated()
            return
        _ip("netns", "add", self.hub)
        self._made.append(self.hub)
        _ip("-n", self.hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.hub, "link", "set", "br0", "up")
        for i, host in enumerate(self.hosts):
            ns = self._add_namespace(host)
            # the pair is made inside the host's namespace, its peer moved to the hub
            _ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"p{i}")
            _ip("-n", ns, "link", "set", f"p{i}", "netns", self.hub)
            _ip("-n", self.hub, "link", "set", f"p{i}", "master", "br0")
            _ip("-n", self.hub, "link", "set", f"p{i}", "up")
            self._address(host)
            if self.delay_ms or self.loss_percent:
                done = _netem(ns, self.delay_ms, self.loss_percent)
                if done.returncode != 0:
                    raise RuntimeError(f"tc netem on {host}: {done.stderr.strip()}")

    def _create_emulated(self) -> None:
        from grid_tuning.nodes.link_emulator import open_tap

        taps: list[int] = []
        try:
            for i, host in enumerate(self.hosts):
                ns = self._add_namespace(host)
                # made here (the switch holds its descriptor), then moved into the host
                name = f"{self._tag}t{i}"
                taps.append(open_tap(name))
                _ip("link", "set", name, "netns", ns)
                _ip("-n", ns, "link", "set", name, "name", "eth0")
                self._address(host)
            self._switch = subprocess.Popen(
                [sys.executable, "-m", "grid_tuning.nodes.link_emulator",
                 "--delay-ms", f"{self.delay_ms:g}", "--loss-percent",
                 f"{self.loss_percent:g}", "--seed", str(self.seed), *map(str, taps)],
                pass_fds=taps, stdout=subprocess.PIPE, text=True)
            if self._switch.stdout.readline().strip() != "ready":
                raise RuntimeError("the lab's link emulator did not start")
        finally:
            for fd in taps:  # the switch's copies keep the devices
                os.close(fd)

    def _add_namespace(self, host: str) -> str:
        ns = self.namespaces[host]
        _ip("netns", "add", ns)
        self._made.append(ns)
        _ip("-n", ns, "link", "set", "lo", "up")
        return ns

    def _address(self, host: str) -> None:
        ns = self.namespaces[host]
        _ip("-n", ns, "addr", "add", f"{self.addresses[host]}/24", "dev", "eth0")
        _ip("-n", ns, "link", "set", "eth0", "up")
        # discovery's multicast leaves through the link (there is no default route)
        _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")

    def destroy(self) -> None:
        if self._switch is not None:
            self._switch.terminate()
            try:
                out, _ = self._switch.communicate(timeout=10)
            except subprocess.TimeoutExpired:  # the namespaces go all the same
                self._switch.kill()
                out, _ = self._switch.communicate()
            if out.strip():
                self.link_counts = json.loads(out.strip().splitlines()[-1])
            self._switch = None
        for ns in reversed(self._made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made.clear()

    def prefix(self, host: str) -> list[str]:
        """The command prefix that runs a command on ``host``."""
        return ["ip", "netns", "exec", self.namespaces[host]]

    def bytes(self, host: str) -> tuple[int, int]:
        """(received, sent) bytes of ``host``'s eth0 so far."""
        out = subprocess.run(["ip", "-n", self.namespaces[host], "-s", "-j", "link", "show",
                              "eth0"], check=True, capture_output=True, text=True).stdout
        stats = json.loads(out)[0]["stats64"]
        return int(stats["rx"]["bytes"]), int(stats["tx"]["bytes"])

    def env(self, domain_id: int, static_peers: bool = False) -> dict[str, str]:
        """The environment of the lab's ROS processes: discovery by multicast over the
        link, or (``static_peers``) none beyond the host itself but unicast to every
        host's address (``ROS_STATIC_PEERS``): nothing multicast leaves a host."""
        env = {**LAB_ENV, "ROS_DOMAIN_ID": str(domain_id)}
        if static_peers:
            env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                       ROS_STATIC_PEERS=";".join(self.addresses.values()))
        return env


def lab_specs(runs: int, quick: bool = True):
    """The screening runs of the quick (or default) plan, seeds of config/experiment.toml,
    cycled to ``runs``."""
    from doe_tuner.designs import full_factorial_2k
    from grid_tuning.experiment.config import load_config
    from grid_tuning.experiment.pipeline import run_seed
    from grid_tuning.experiment.runs import RunSpec

    config = load_config(quick=quick)
    design = full_factorial_2k({n: (f.low, f.high) for n, f in config.factors.items()})
    rows = design.natural[list(config.factors)].to_dict("records")
    specs = [RunSpec(run_id=i + 1, seed=run_seed(config.seed, "screening", i % len(rows)),
                     parameters={**config.normal_parameters, **rows[i % len(rows)]})
             for i in range(runs)]
    return config, specs


def _tuner(argv: list[str]) -> int:
    """Dispatch ``--runs`` runs to ``--workers`` workers; print progress, then JSON."""
    import argparse

    from grid_tuning.ros.rosenv import prepare_ros_environment

    parser = argparse.ArgumentParser(prog="netns_lab tuner")
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--chunk-runs", type=int, default=128)
    parser.add_argument("--t-final", type=float, default=None)
    parser.add_argument("--default-plan", action="store_true",
                        help="the default plan's screening (2^7), not the quick plan's")
    parser.add_argument("--trace-bus", type=int, default=None,
                        help="also gather that machine's voltage trace (the states cross)")
    args = parser.parse_args(argv)
    prepare_ros_environment()
    from rclpy.parameter import Parameter

    from grid_tuning.nodes import common
    from grid_tuning.nodes.tuner_node import TunerNode
    from grid_tuning.ros.session import ros_session

    config, specs = lab_specs(args.runs, quick=not args.default_plan)
    t_final = args.t_final or config.t_final
    with ros_session("lab_tuner") as session:
        tuner = TunerNode(context=session.context, parameter_overrides=[
            Parameter("chunk_runs", value=args.chunk_runs),
            Parameter("heartbeat_timeout", value=3.0),
            Parameter("discovery_timeout", value=60.0)])
        session.executor.add_node(tuner)
        dispatcher = tuner.make_dispatcher(
            session.executor, {f"/worker_{i}" for i in range(args.workers)},
            episode_settings={"dt": config.dt, "t_final": t_final},
            load_settings=common.load_settings(config),
            plant_settings=common.plant_settings(config),
            parameter_defaults=common.parameter_defaults(config))
        started = time.monotonic()
        dispatcher.wait_for_workers(args.workers)
        ready = time.monotonic()

        def progress(phase, done, total):
            print(f"progress {done}/{total}", flush=True)

        outcomes = dispatcher.run("screening", specs, progress, trace_bus=args.trace_bus)
        done = time.monotonic()
        print(json.dumps({
            "discovery": ready - started, "wall": done - ready, "t_final": t_final,
            "dt": config.dt, "quick": not args.default_plan,
            "traced_states": sum(len(o.traces["t"]) for o in outcomes if o.traces),
            "runs": [{"run_id": o.spec.run_id, "seed": o.spec.seed,
                      "parameters": o.spec.parameters, "objective": o.objective,
                      "worker": o.worker, "attempt": o.attempt} for o in outcomes],
            "repeated": [vars(r) for r in dispatcher.repetitions]}), flush=True)
        dispatcher.destroy()
    return 0


def run_tuner(lab: NetnsLab, domain_id: int, *args: str, on_progress=None,
              timeout: float = 300.0, static_peers: bool = False) -> dict:
    """Run the lab's tuner (``tuner`` host) with ``args``; its JSON result, or a
    RuntimeError with its error output."""
    from grid_tuning.ros.rosenv import prepare_ros_environment

    env = dict(prepare_ros_environment(dict(os.environ)))
    env.update(lab.env(domain_id, static_peers))
    process = subprocess.Popen(
        [*lab.prefix("tuner"), sys.executable, "-m", "grid_tuning.nodes.netns_lab", "tuner",
         *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    timer = threading.Timer(timeout, process.kill)
    timer.start()
    try:
        lines = []
        for line in process.stdout:
            lines.append(line)
            if line.startswith("progress") and on_progress is not None:
                on_progress(line)
        process.wait()
    finally:
        timer.cancel()
        if process.poll() is None:
            process.kill()
    if process.returncode != 0 or not lines:
        raise RuntimeError(f"the lab's tuner failed (status {process.returncode}): "
                           + process.stderr.read()[-3000:])
    return json.loads(lines[-1])


def in_process_objectives(runs: list[dict], t_final: float, dt: float,
                          quick: bool = True) -> list[float]:
    """The same runs in process (the plan's model readings), for comparison."""
    from grid_tuning.experiment.config import load_config
    from grid_tuning.experiment.runners import InProcessRunner
    from grid_tuning.experiment.runs import RunSpec

    config = load_config(quick=quick)
    case, model, _ = config.model_setup()
    runner = InProcessRunner(case, model, dt=dt, t_final=t_final)
    specs = [RunSpec(r["run_id"], r["seed"], r["parameters"]) for r in runs]
    return [o.objective for o in runner.run("lab", specs)]


def worker_nodes(lab: NetnsLab, host: str, index: int, plant_args=()) -> list:
    """NodeProcesses of worker ``index`` (plant and load, /worker_<index>) on ``host``."""
    from grid_tuning.ros.launch import worker_processes

    nodes = worker_processes(index + 1, list(plant_args))[2 * index:]
    for node in nodes:
        node.argv = [*lab.prefix(host), *node.argv]
    return nodes


if __name__ == "__main__":
    if sys.argv[1:2] == ["tuner"]:
        raise SystemExit(_tuner(sys.argv[2:]))
    raise SystemExit(f"usage: python -m {Path(__file__).stem} tuner [--runs N] ...")
