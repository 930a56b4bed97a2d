"""The tuner's view of its workers: who is there, who is alive, who is free.

A worker is a plant and its load node under one namespace (``/worker_0/plant``,
``/worker_0/load``); either one failing fails the worker. Liveness does not come from the
ROS graph (a SIGKILLed node's name lingers until its DDS lease expires; a node stopped for
longer than the lease may never reappear in the graph although it works again). It comes
from what the nodes do:

- their heartbeats (:func:`grid_tuning.ros.heartbeat.start_heartbeat`, from their own
  executors): a worker is *heard* while both nodes beat within ``heartbeat_timeout``; the
  stamp in a beat tells one process of a node from the next (a restart), and two stamps
  alternating under one name are two processes with the same name;
- the ``run_episode`` action server (``run_batch`` for chunked dispatch) being ready
  (matched);
- for the workers this experiment started, the death of their processes, reported by the
  supervisor (:meth:`WorkerPool.lost`): a lost member is not used again until a new process
  of it is heard.

A worker that hung and came back is heard again and used again; nothing drops a worker for
good.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from grid_tuning.experiment.runs import RunSpec
from grid_tuning.nodes import common
from grid_tuning.ros import heartbeat

#: The two nodes of a worker, by their name under the worker's namespace.
MEMBERS = ("plant", "load")


@dataclass
class Worker:
    """One worker and what the tuner knows about it."""

    namespace: str
    episodes: object  # ActionClient of <ns>/run_episode
    load_parameters: object | None = None  # AsyncParameterClient of <ns>/load (load_settings)
    plant_parameters: object | None = None  # AsyncParameterClient of <ns>/plant (readings)
    configured: dict[str, bool] = field(default_factory=lambda: dict.fromkeys(MEMBERS, False))
    heard: dict[str, float] = field(default_factory=dict)  # member -> last beat (monotonic)
    stamps: dict[str, tuple] = field(default_factory=dict)  # member -> its process's stamp
    lost: dict[str, str] = field(default_factory=dict)  # member -> why (its process died)
    # the attempt in progress
    spec: RunSpec | None = None
    attempt: int = 0
    token: int = 0  # identifies the dispatch, so answers to given-up ones are ignored
    goal_handle: object | None = None
    started: float = 0.0
    last_progress: float = 0.0
    retry_after: float = 0.0  # refused a goal (busy with an episode given up): wait
    # a chunk of runs in progress (run_batch): run id -> (spec, attempt) not finished yet
    batches: object | None = None  # ActionClient of <ns>/run_batch (chunked dispatch)
    chunk: dict[int, tuple[RunSpec, int]] = field(default_factory=dict)
    chunk_runs: int = 0  # runs in the chunk when it was sent

    @property
    def name(self) -> str:
        return f"{self.prefix}/plant"

    @property
    def prefix(self) -> str:
        return self.namespace.rstrip("/")

    @property
    def busy(self) -> bool:
        return self.spec is not None or bool(self.chunk)

    def unfinished(self) -> list[tuple[RunSpec, int]]:
        """(spec, attempt) of the runs given to this worker and not finished yet."""
        if self.chunk:
            return list(self.chunk.values())
        return [(self.spec, self.attempt)] if self.spec is not None else []

    def clear(self) -> None:
        """Nothing in progress any more."""
        self.spec, self.goal_handle, self.token = None, None, 0
        self.chunk = {}

    def action_ready(self) -> bool:
        return (self.batches or self.episodes).server_is_ready()

    def silent_member(self, now: float, timeout: float) -> str | None:
        """The first member not heard within ``timeout`` (None: both beat)."""
        for member in MEMBERS:
            if now - self.heard.get(member, -float("inf")) > timeout:
                return member
        return None

    def settings_ready(self) -> bool:
        """The nodes can take the plan's settings, or have them: a request sent before the
        parameter services are matched would be lost."""
        return all(client is None or self.configured[member] or client.services_are_ready()
                   for member, client in (("load", self.load_parameters),
                                          ("plant", self.plant_parameters)))


class WorkerPool:
    """Workers found from their heartbeats (only ``namespaces`` if given), with liveness."""

    def __init__(self, node, *, namespaces: set[str] | None, heartbeat_timeout: float,
                 want_load_settings: bool, want_plant_settings: bool, log,
                 chunked: bool = False):
        from std_msgs.msg import Header

        self._node = node
        self._namespaces = namespaces
        self._timeout = heartbeat_timeout
        self._want = {"load": want_load_settings, "plant": want_plant_settings}
        self._log = log
        self._chunked = chunked  # runs go out in chunks (run_batch), not one by one
        self.workers: dict[str, Worker] = {}
        self.duplicates: dict[str, set] = {}  # node name -> stamps of its processes
        self._history: dict[str, list] = {}  # node name -> stamps seen, in order
        self._subscription = node.create_subscription(
            Header, heartbeat.HEARTBEAT_TOPIC, self._on_heartbeat, heartbeat.heartbeat_qos(256))
        for namespace in sorted(namespaces or ()):
            self._add(namespace)

    # -- heartbeats --------------------------------------------------------------------
    def _on_heartbeat(self, beat) -> None:
        namespace, _, member = beat.frame_id.rpartition("/")
        namespace = namespace or "/"
        if member not in MEMBERS:
            return
        worker = self.workers.get(namespace)
        if worker is None:
            if self._namespaces is not None or member != "plant":
                return
            worker = self._add(namespace)
        stamp = (beat.stamp.sec, beat.stamp.nanosec)
        known = worker.stamps.get(member)
        if stamp != known:
            history = self._history.setdefault(beat.frame_id, [])
            if stamp in history:  # an earlier process beats again: two under one name
                self.duplicates.setdefault(beat.frame_id, set()).update({stamp, known})
                return
            history.append(stamp)
            if known is not None:
                self._log.info(f"{beat.frame_id}: a new process (restarted)")
                worker.configured[member] = False  # it starts from its own defaults
            worker.stamps[member] = stamp
            if worker.lost.pop(member, None) is not None:
                self._log.info(f"worker {worker.name}: {beat.frame_id} is back")
        worker.heard[member] = time.monotonic()

    def duplicated_names(self) -> list[str]:
        """Node names under which more than one process beats."""
        return sorted(self.duplicates)

    def _add(self, namespace: str) -> Worker:
        from grid_tuning_msgs.action import RunBatch, RunEpisode
        from rclpy.action import ActionClient
        from rclpy.parameter_client import AsyncParameterClient

        prefix = namespace.rstrip("/")
        worker = Worker(
            namespace, ActionClient(self._node, RunEpisode, f"{prefix}/{common.EPISODE_ACTION}"),
            load_parameters=(AsyncParameterClient(self._node, f"{prefix}/load")
                             if self._want["load"] else None),
            plant_parameters=(AsyncParameterClient(self._node, f"{prefix}/plant")
                              if self._want["plant"] else None),
            batches=(ActionClient(self._node, RunBatch, f"{prefix}/{common.BATCH_ACTION}")
                     if self._chunked else None))
        self.workers[namespace] = worker
        if self._namespaces is None:
            self._log.info(f"worker found: {worker.name}")
        return worker

    # -- liveness ----------------------------------------------------------------------
    def lost(self, namespace: str, member: str, why: str) -> Worker | None:
        """The supervisor saw ``member`` of the worker at ``namespace`` die."""
        worker = self.workers.get(namespace)
        if worker is not None:
            worker.lost[member] = why
            worker.heard.pop(member, None)
        return worker

    def usable(self, worker: Worker, now: float) -> bool:
        """Alive and able to take a run now (it may be busy)."""
        return (not worker.lost and worker.silent_member(now, self._timeout) is None
                and now >= worker.retry_after and worker.action_ready()
                and worker.settings_ready())

    def free(self, now: float) -> list[Worker]:
        return [w for w in self.workers.values() if not w.busy and self.usable(w, now)]

    def alive(self, now: float) -> list[Worker]:
        return [w for w in self.workers.values() if self.usable(w, now)]

    def failing(self, worker: Worker, now: float) -> str | None:
        """Why a busy worker can no longer be counted on (None: it can)."""
        if worker.lost:
            return "; ".join(worker.lost.values())
        member = worker.silent_member(now, self._timeout)
        if member is not None:
            return (f"{worker.prefix}/{member} fell silent (no heartbeat for "
                    f"{self._timeout:g} s: hung, stopped or dead)")
        return None

    def describe(self, now: float) -> str:
        parts = []
        for worker in self.workers.values():
            why = self.failing(worker, now)
            parts.append(f"{worker.name} " + (why if why else (
                "busy" if worker.busy else "ready" if self.usable(worker, now)
                else "not ready (action server or parameter services not matched)")))
        return "; ".join(parts) or "none found"

    def destroy(self) -> None:
        self._node.destroy_subscription(self._subscription)
        for worker in self.workers.values():
            worker.episodes.destroy()
            if worker.batches is not None:
                worker.batches.destroy()
