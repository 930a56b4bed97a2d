"""The experiment's recording kept whole: a dead recorder replaced, the log checked, gaps
filled, and what the log holds stated exactly.

- The recorder writes ``experiment.mcap``. If it dies, :meth:`RecordingKeeper.replace`
  starts a new one writing the next segment (``experiment_1.mcap`` ...; at most
  ``restarts`` times) and waits until it hears every topic before the dispatch goes on.
  One that hangs (its heartbeat silent for :data:`HUNG_AFTER` while its process lives:
  stopped, deadlocked) is killed, and so replaced the same way
  (:meth:`RecordingKeeper.hung`).
  The plan and the accepted attempts travel on a latched topic, so every segment has them.
- At the end (:meth:`RecordingKeeper.finish`) the recorder is stopped first (the workers are
  still up) and the log is checked: every accepted run must have all its states under its
  accepted attempt. Runs that are not complete (lost while no recorder listened, or in the
  flushed-late tail of a killed segment, or dropped by a recorder that fell behind) are run
  again into a new segment, and must give bit-identical objectives. What is still missing
  after that is named: the claim that ``gridtune analyze mcap`` reproduces results.json is
  then withdrawn, loudly, in the summary and the report.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from grid_tuning.experiment.runs import RunFailed, RunOutcome
from grid_tuning.recording.recorder_node import NODE_NAME as RECORDER_NODE
from grid_tuning.recording.segments import segment_path, state_coverage

#: Rounds of "run the missing runs again into a new segment" at the end.
REPAIR_ROUNDS = 2
#: Seconds to wait for a dead recorder's participant to leave the graph (Fast DDS's own
#: default lease is 20 s, should a user's profile restore it).
STALE_TIMEOUT = 25.0
#: Seconds of heartbeat silence after which a live recorder counts as hung. Longer than a
#: worker's heartbeat timeout: killing the recorder spends one of its restarts, and one
#: that is only starved of CPU catches up (tests/experiment/test_fault_matrix.py, the CPU
#: hog); a stopped one would lose what overflows its writers' histories meanwhile.
HUNG_AFTER = 10.0


class RecordingKeeper:
    """The recorder process ``process`` (a NodeProcess of ``group``) writing ``first`` and
    its successors; ``session``/``node``: this process's ROS session and node, to see the
    recorder's subscriptions to ``topics``."""

    def __init__(self, group, process, first: Path, *, restarts: int, session, node,
                 topics: list[str], log: Callable[[str], None] = print):
        self._group = group
        self.process = process  # the recorder's NodeProcess (restarted in place)
        self._first = Path(first)
        self._restarts = restarts
        self._session = session
        self._node = node
        self._topics = topics
        self._stale: set = set()  # subscriptions of dead recorders (linger in the graph)
        self._log = log
        self.segments: list[Path] = [self._first]
        self.rerecorded: list[int] = []
        self.mismatches: list[str] = []
        self.summary: dict = {}
        self._last_beat: float | None = None  # monotonic time of the recorder's last beat
        self._last_check = 0.0  # of hung(): the beats are only heard while the dispatch runs
        from std_msgs.msg import Header

        from grid_tuning.ros.heartbeat import HEARTBEAT_TOPIC, heartbeat_qos

        self._beats = node.create_subscription(Header, HEARTBEAT_TOPIC, self._on_beat,
                                               heartbeat_qos(256))

    def _on_beat(self, beat) -> None:
        if beat.frame_id == self.process.name:
            self._last_beat = time.monotonic()

    def hung(self) -> str | None:
        """Why the recorder counts as hung (its process lives, its heartbeat was heard and
        has been silent for :data:`HUNG_AFTER`), or None."""
        now, last_check = time.monotonic(), self._last_check
        self._last_check = now
        if not self.alive or self._last_beat is None:
            return None
        if now - last_check > 1.0:  # not listening meanwhile (the tuner between phases):
            self._last_beat = max(self._last_beat, now)  # its silence counts from now
            return None
        silent = now - self._last_beat
        if silent < HUNG_AFTER:
            return None
        return (f"{self.process.name} hung (no heartbeat for {silent:.1f} s while its process "
                "lived)")

    def kill_hung(self) -> None:
        """Kill the hung recorder (its death is then handled as any other: :meth:`replace`)."""
        self.process.process.kill()
        self.process.process.wait()

    @property
    def alive(self) -> bool:
        return not self.process.expected_exit and self.process.process.poll() is None

    def _subscriptions(self, topic: str) -> list:
        return [info for info in self._node.get_subscriptions_info_by_topic(topic)
                if info.node_name == RECORDER_NODE]

    def wait_subscribed(self, timeout: float = 20.0) -> None:
        """Go on only once the (current) recorder subscribes to the metadata and every
        worker topic, and a killed predecessor's subscriptions have left the graph, so that
        no message of the next episode is missing from the log.

        The successor usually takes over the dead recorder's DDS participant id and ports;
        until the others drop the dead participant (its lease, 5 s in the project's Fast
        DDS profile), what they send there does not reach the successor (see
        ``ros/fastdds_profiles.xml``)."""
        def missing() -> list[str]:
            return [t for t in self._topics if not any(
                bytes(info.endpoint_gid) not in self._stale for info in self._subscriptions(t))]

        def lingering() -> bool:
            return any(bytes(info.endpoint_gid) in self._stale
                       for topic in self._topics for info in self._subscriptions(topic))

        def died() -> bool:
            return self.process.process.poll() is not None

        if self._stale and not self._session.wait_for(
                lambda: not lingering() or died(), STALE_TIMEOUT):
            self._log(f"note: the dead recorder was still in the ROS graph after "
                      f"{STALE_TIMEOUT:g} s (a Fast DDS lease longer than the project's "
                      "5 s?): the new recorder may miss messages; the log is checked and "
                      "completed at the end")
        if not self._session.wait_for(lambda: not missing() or died(), timeout):
            raise RunFailed(f"the recorder did not subscribe to {', '.join(missing())} "
                            f"within {timeout:g} s (see its log in the output directory's "
                            "logs/)")
        if died():
            raise RunFailed(self._group.describe_death(self.process))

    def _start_next(self) -> Path:
        self._stale |= {bytes(info.endpoint_gid) for topic in self._topics
                        for info in self._subscriptions(topic)}
        self._last_beat = None  # the successor is watched once it is heard
        path = segment_path(self._first, len(self.segments))
        argv = list(self.process.argv)
        argv[argv.index(str(self.segments[-1]))] = str(path)
        self.segments.append(path)
        self._group.restart(self.process, argv)
        self.wait_subscribed()
        return path

    def replace(self) -> str:
        """The recorder died: start the next segment (or say why not). A new recorder
        that dies before it hears every topic counts as one more death."""
        what = []
        while len(self.segments) <= self._restarts:
            try:
                path = self._start_next()
            except RunFailed as exc:
                what.append(f"its successor failed ({exc})")
                continue
            return "; ".join([*what, f"restarted, writing {path.name}"])
        self._group.give_up(self.process)
        return "; ".join([*what, f"not restarted (the recorder used its {self._restarts} "
                                 "restarts): the log misses what follows"])

    def finish(self, accepted: dict[str, list[RunOutcome]], n_steps: int,
               rerun: Callable[[str, list[RunOutcome]], list[str]]) -> dict:
        """Stop the recorder, check the log, re-record what it lacks; the summary."""
        for round_ in range(REPAIR_ROUNDS + 1):
            if self.alive:
                self._group.stop_node(self.process)
            coverage = state_coverage(self.segments)
            missing = {phase: [o for o in outs
                               if not coverage.complete(o.spec.run_id, o.attempt, n_steps)]
                       for phase, outs in accepted.items()}
            missing = {phase: outs for phase, outs in missing.items() if outs}
            if not missing or round_ == REPAIR_ROUNDS or len(self.segments) > self._restarts:
                break
            ids = sorted(o.spec.run_id for outs in missing.values() for o in outs)
            path = self._start_next()
            self._log(f"note: the log lacks states of run(s) {_ids(ids)}: recording them "
                      f"again into {path.name}")
            try:
                for phase, outs in missing.items():
                    self.mismatches += rerun(phase, outs)
            except RunFailed as exc:
                self.mismatches.append(f"re-recording failed: {exc}")
                break
            self.rerecorded += ids
        self.summary = self._summarise(coverage, accepted, missing, n_steps)
        return self.summary

    def _summarise(self, coverage, accepted, missing, n_steps) -> dict:
        runs = sum(len(outs) for outs in accepted.values())
        lacking = sorted(o.spec.run_id for outs in missing.values() for o in outs)
        states = runs * (n_steps + 1)
        files = ", ".join(
            s["file"] + ("" if s["complete"] else f" (cut short: {s['problem']}; read by "
                                                   "recovery)")
            for s in coverage.segments)
        reproducible = not lacking and not self.mismatches
        if reproducible:
            statement = (f"{files} hold{'s' if len(coverage.segments) == 1 else ''} the plan "
                         f"and every accepted run's states and objective ({runs} runs, "
                         f"{states} plant states): `gridtune analyze mcap` reproduces "
                         "results.json")
        else:
            statement = (f"{files}: the log does NOT hold all states and the objective of run(s) "
                         f"{_ids(lacking)}" if lacking else f"{files}: re-recorded runs differ")
            statement += ("; " + "; ".join(self.mismatches) if self.mismatches else "")
            statement += ": `gridtune analyze mcap` will not reproduce results.json"
        if self.rerecorded:
            statement += (f" (run(s) {_ids(sorted(set(self.rerecorded)))} were recorded again "
                          "at the end)")
        return {"segments": coverage.segments, "runs": runs, "states": states,
                "missing_runs": lacking, "rerecorded_runs": sorted(set(self.rerecorded)),
                "mismatches": list(self.mismatches), "reproducible": reproducible,
                "statement": statement}


def _ids(ids) -> str:
    return ", ".join(str(i) for i in ids)
