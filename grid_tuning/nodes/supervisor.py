"""The experiment's node processes watched from the dispatch loop: a death is handled at once.

A dead plant or load node fails its worker: the dispatcher is told
(:meth:`~grid_tuning.nodes.dispatcher.EpisodeDispatcher.lost`), so the worker's run is
repeated elsewhere without waiting for any timeout, and the node is started again, at most
``restarts`` times per worker; the restarted node is used once it is heard. A dead recorder
is replaced by one writing the next segment of the log
(:class:`~grid_tuning.nodes.recording_keeper.RecordingKeeper`), and so is a hung one, once
killed. Every event is kept in
:attr:`Supervisor.events` for the summary and the report.
"""

from __future__ import annotations

from collections.abc import Callable

from grid_tuning.experiment.runs import RunFailed


class Supervisor:
    """Called by the dispatcher (``dispatcher.supervise``) about every 0.1 s."""

    def __init__(self, group, dispatcher, *, restarts: int, keeper=None,
                 log: Callable[[str], None] = print):
        self._group = group
        self._dispatcher = dispatcher
        self._restarts = restarts
        self._keeper = keeper
        self._log = log
        self._used: dict[str, int] = {}  # worker namespace -> restarts so far
        self._given_up: dict[str, str] = {}  # worker namespace -> its last death
        self.events: list[str] = []

    def __call__(self) -> None:
        hung = self._keeper.hung() if self._keeper is not None else None
        if hung:
            self._keeper.kill_hung()  # its death follows below, as any recorder's
            self._note(f"{hung}: killed")
        for node in self._group.died():
            death = self._group.describe_death(node, tail_lines=0)
            if node.log_path:
                death += f" (its output: {node.log_path})"
            if self._keeper is not None and node is self._keeper.process:
                self._note(f"{death}; " + self._keeper.replace())
                continue
            namespace, _, member = node.name.rpartition("/")
            self._dispatcher.lost(namespace, member, death)
            used = self._used.get(namespace, 0)
            if used < self._restarts:
                self._used[namespace] = used + 1
                self._group.restart(node)
                self._note(f"{death}; restarted ({used + 1} of {self._restarts} restarts of "
                           f"{namespace})")
            else:
                self._group.give_up(node)
                self._given_up[namespace] = self._group.describe_death(node)  # + last lines
                self._note(f"{death}; not restarted ({namespace} used its {self._restarts} "
                           "restarts): the experiment goes on with the other workers")
        self._refuse_if_no_worker_is_left()

    def _refuse_if_no_worker_is_left(self) -> None:
        """Every worker this experiment started is given up (e.g. its plant dies at every
        start): no run can go on, so say why at once instead of after the timeouts (and
        at every later call: the dispatcher may try once more to wait for a worker)."""
        workers = {n.name.rpartition("/")[0] for n in self._group.nodes
                   if self._keeper is None or n is not self._keeper.process}
        if workers and workers <= set(self._given_up):
            raise RunFailed("no worker is left: every one died and used its "
                            f"{self._restarts} restarts; " + "; ".join(
                                self._given_up[w] for w in sorted(workers)))

    def _note(self, message: str) -> None:
        self.events.append(message)
        self._log(f"note: {message}")
