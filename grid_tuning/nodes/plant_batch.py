"""The plant's ``run_batch`` action (grid_tuning_msgs/action/RunBatch): a chunk of runs
integrated vectorised, in lock step with the load node, one message per block of steps.

For each sub-batch (at most the plant parameter ``batch_size`` runs) the plant publishes the
initial states, asks the load node for every run's demand with one ``batch_demand_request``
per :data:`common.DEMAND_BLOCK` steps, integrates each ``load_demands`` block as it arrives
(:mod:`grid_tuning.nodes.batch_core`) and publishes the states of that block in one
``plant_states`` message; when the horizon is reached it publishes each run's objective on
``run_objective`` and sends the sub-batch's objectives as feedback at once (the dispatcher
keeps them even if the worker dies later in the chunk). ``steps_per_message`` is the block
length the plant asks for; with ``step_period`` > 0 one block is integrated per
step_period x its steps of wall time (live demos). A live change of a controller parameter
applies to every run of the sub-batch from its next block; those runs report the step (and
the dispatcher repeats them). A missing block for ``demand_timeout`` fails the chunk as the
worker's fault.
"""

from __future__ import annotations

import time

from grid_tuning.experiment.runners import BATCH_STEPS
from grid_tuning.nodes import common, node_parameters, plant_parameters
from grid_tuning.nodes.batch_core import SubBatch, plan_chunk, state_message

try:
    from grid_tuning_msgs.action import RunBatch, RunEpisode
    from rclpy.action import ActionServer, CancelResponse, GoalResponse

    RUN_FAULT, WORKER_FAULT = RunEpisode.Result.FAILURE_RUN, RunEpisode.Result.FAILURE_WORKER
except ImportError:  # pragma: no cover - ROS is part of the project's environment
    RunBatch = None

#: A block this overdue [s] is asked for again (the first request may precede discovery).
REQUEST_RETRY = 0.5
#: Feedback (the client's sign of life) at least this often while a sub-batch runs [s].
FEEDBACK_PERIOD = 0.25


def declare_parameters(node) -> None:
    """The batch parameters of the plant (before its check of unknown overrides)."""
    node.declare_parameter("batch_size", 32, node_parameters.integer_descriptor(
        "most runs of a chunk integrated together (a longer chunk runs in sub-batches, each "
        "reported as it finishes) [-]", 1, 4096))
    node.declare_parameter("steps_per_message", 50, node_parameters.integer_descriptor(
        "steps of every run carried by one load_demands / plant_states message of a chunk "
        "[-]", 1, common.DEMAND_BLOCK))


class BatchServer:
    """``run_batch`` on ``plant`` (a PlantNode: its case, parameters and logger)."""

    def __init__(self, plant, result_timeout: float):
        from grid_tuning_msgs.msg import (
            BatchDemandRequest,
            LoadDemandBatch,
            PlantStateBatch,
            RunObjective,
        )

        self._plant = plant
        self._msgs = (PlantStateBatch, RunObjective, BatchDemandRequest)
        self._state_pub = plant.create_publisher(PlantStateBatch, common.PLANT_STATES_TOPIC,
                                                 common.episode_publisher_qos(256))
        self._request_pub = plant.create_publisher(
            BatchDemandRequest, common.BATCH_DEMAND_REQUEST_TOPIC,
            common.episode_publisher_qos())
        plant.create_subscription(LoadDemandBatch, common.LOAD_DEMANDS_TOPIC, self._on_demand,
                                  common.reliable_qos(256))
        self._demand_topic = plant.resolve_topic_name(common.LOAD_DEMANDS_TOPIC)
        self._sub: SubBatch | None = None
        self._next: SubBatch | None = None  # the following sub-batch (its demand prefetched)
        self._goal_handle = None
        self._future = None
        self._batches = 0
        self._last_feedback = 0.0
        self._action = ActionServer(
            plant, RunBatch, common.BATCH_ACTION, execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            result_timeout=result_timeout)
        plant.create_timer(0.05, self._check_timeout)

    @property
    def busy(self) -> bool:
        return self._goal_handle is not None

    @property
    def log(self):
        return self._plant.get_logger()

    def describe(self) -> str:
        sub = self._sub
        where = f", step {sub.next_step - 1} of {sub.n_steps}" if sub is not None else ""
        return f"a chunk of runs is running{where}"

    def parameters_changed(self, changed: dict[str, float]) -> None:
        """A live set of controller parameters while a chunk runs."""
        if self._sub is not None:
            self._sub.note_change(changed)
            self.log.info(f"runs {self._sub.run_ids}: " + ", ".join(
                f"{k}={v:g} pu" for k, v in changed.items()) + f" from step "
                f"{self._sub.next_step}")

    # -- the goal -------------------------------------------------------------------------
    def _on_goal(self, goal):
        if self.busy or self._plant.episode_running():
            self.log.warning(f"rejected a chunk of {len(goal.run_ids)} runs: busy")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _refused(self, goal_handle, failure: int, message: str):
        goal_handle.abort()
        return RunBatch.Result(success=False, failure=failure, message=message)

    async def _execute(self, goal_handle):
        plant, goal = self._plant, goal_handle.request
        if self.busy or plant.episode_running():
            return self._refused(goal_handle, WORKER_FAULT, "another episode is running")
        # before the chunk counts as running: grid changes allowed
        reason = plant_parameters.set_from_goal(plant, goal.setting_names, goal.setting_values)
        if reason is not None:
            return self._refused(goal_handle, RUN_FAULT, f"settings refused: {reason}")
        self._goal_handle = goal_handle
        try:
            try:
                n_steps = plant._step_count()
                if n_steps == 0:
                    raise ValueError("t_final = 0 (a run without horizon) cannot be batched")
                # a sub-batch keeps every state of its runs: at most BATCH_STEPS run-steps
                size = min(int(plant.get_parameter("batch_size").value),
                           max(1, BATCH_STEPS // n_steps))
                subs = plan_chunk(goal, plant._case, size)
            except ValueError as exc:
                return self._refused(goal_handle, RUN_FAULT, f"parameters refused: {exc}")
            dt = float(plant.get_parameter("dt").value)
            t_final = float(plant.get_parameter("t_final").value)
            objectives, failed = [], []
            for index, runs in enumerate(subs):
                following = subs[index + 1] if index + 1 < len(subs) else None
                outcome = await self._run_sub_batch(runs, following, n_steps, dt, t_final)
                if isinstance(outcome, RunBatch.Result):
                    goal_handle.canceled() if goal_handle.is_cancel_requested \
                        else goal_handle.abort()
                    return outcome
                objectives += outcome[0]
                failed += outcome[1]
            goal_handle.succeed()
            return RunBatch.Result(success=True, objectives=objectives,
                                   failed_run_ids=[r for r, _ in failed],
                                   failed_messages=[m for _, m in failed])
        finally:
            self._goal_handle = self._sub = self._future = self._next = None

    def _sub_batch(self, runs, n_steps: int, dt: float, ask: bool = False) -> SubBatch:
        """A new sub-batch; ``ask``: its demand asked for before its stepper is set up."""
        self._batches += 1
        return SubBatch.start(self._batches, runs, self._plant._case, n_steps, dt,
                              before_set_up=self._request if ask else None)

    async def _run_sub_batch(self, runs, following, n_steps: int, dt: float, t_final: float):
        """Integrate one sub-batch (``runs``), with the first block of demand of the
        ``following`` one asked for at once: the load node draws it while this one is
        integrated. (objectives, failed) or a failed RunBatch.Result."""
        from rclpy.task import Future

        plant = self._plant
        try:
            sub = (self._next if self._next is not None and self._next.runs == runs
                   else self._sub_batch(runs, n_steps, dt, ask=True))
            self._next = None
            self._request(sub)  # first: the load node draws while the next one is set up
            # (a no-op when asked for already: prefetched, or just above)
            self._next = self._sub_batch(following, n_steps, dt) if following else None
        except ValueError as exc:
            return RunBatch.Result(success=False, failure=RUN_FAULT,
                                   message=f"parameters refused: {exc}")
        sub.last_progress = time.monotonic()  # (a prefetched one waited for its turn)
        self._sub, self._future = sub, Future()
        period = float(plant.get_parameter("step_period").value)
        # paced (live demos, fault drills): one block per tick of step_period x its steps
        timer = plant.create_timer(
            period * int(plant.get_parameter("steps_per_message").value),
            lambda: self._advance(paced=True)) if period > 0 else None
        self._publish_states(sub, 0, 1)
        if self._next is not None:
            self._request(self._next)
        if sub.ready() and period == 0.0:  # its first block came while the last one ran
            plant.executor.create_task(self._advance)
        try:
            result = await self._future
        finally:
            if timer is not None:
                plant.destroy_timer(timer)
        if result is not None:
            return result
        PlantStateBatch, RunObjective, _ = self._msgs
        finished, failed = sub.outcomes(plant._case, t_final, RunObjective)
        for msg in finished:
            plant.publish_objective(msg)
        for run_id, why in failed:
            self.log.error(f"run {run_id}: {why}")
        self._goal_handle.publish_feedback(RunBatch.Feedback(
            step=n_steps, steps_total=n_steps, finished=finished,
            failed_run_ids=[r for r, _ in failed], failed_messages=[m for _, m in failed]))
        self._last_feedback = time.monotonic()
        return finished, failed

    def _end(self, result) -> None:
        if self._future is not None and not self._future.done():
            self._future.set_result(result)

    # -- lock step ------------------------------------------------------------------------
    def _on_demand(self, msg) -> None:
        if self._next is not None and msg.batch_id == self._next.batch_id:
            self._next.add_demand(msg)  # the next sub-batch's first block, kept
            return
        sub = self._sub
        if sub is None or not sub.add_demand(msg):
            return  # a late block of an ended sub-batch, or another plant's
        if sub.ready() and float(self._plant.get_parameter("step_period").value) == 0.0:
            # integrated here, in the callback: a task would cost another trip through the
            # executor's wait set for every block (the plant is the critical path)
            self._advance()

    def _advance(self, paced: bool = False) -> None:
        sub, handle = self._sub, self._goal_handle
        if sub is None or self._future is None or self._future.done():
            return
        if handle.is_cancel_requested:
            self._end(RunBatch.Result(success=False, failure=WORKER_FAULT,
                                      message="cancelled"))
            return
        while sub.ready():
            try:
                first, count = sub.advance()
            except ValueError as exc:  # bad data: the worker's
                self._end(RunBatch.Result(success=False, failure=WORKER_FAULT,
                                          message=f"step {sub.next_step}: {exc}"))
                return
            self._publish_states(sub, first, count)
            if sub.done:
                self._end(None)
                return
            self._request(sub)
            if paced:
                break
        now = time.monotonic()
        if now - self._last_feedback >= FEEDBACK_PERIOD:
            self._last_feedback = now
            handle.publish_feedback(RunBatch.Feedback(step=sub.next_step - 1,
                                                      steps_total=sub.n_steps))

    def _publish_states(self, sub: SubBatch, first: int, count: int) -> None:
        self._state_pub.publish(state_message(self._msgs[0], sub, self._plant._case, first,
                                              count, list(self._plant._specs)))

    def _request(self, sub: SubBatch, force: bool = False) -> None:
        """Ask for the next block of demand, once the load node can hear us."""
        if (self._request_pub.get_subscription_count() == 0
                or self._plant.count_publishers(self._demand_topic) == 0):
            return
        wanted = sub.next_request(force)
        if wanted is None:
            return
        self._request_pub.publish(self._msgs[2](
            batch_id=sub.batch_id, run_ids=sub.run_ids, attempts=[r.attempt for r in sub.runs],
            seeds=[r.seed for r in sub.runs], first_step=wanted[0], count=wanted[1],
            n_steps=sub.n_steps, dt=sub.dt,
            steps_per_message=int(self._plant.get_parameter("steps_per_message").value)))

    def _check_timeout(self) -> None:
        sub = self._sub
        if sub is None or self._future is None or self._future.done():
            return
        now = time.monotonic()
        if not sub.ready() and now - max(sub.requested_at, sub.last_progress) > REQUEST_RETRY:
            self._request(sub, force=True)
        timeout = float(self._plant.get_parameter("demand_timeout").value)
        if now - sub.last_progress > timeout:
            self._end(RunBatch.Result(success=False, failure=WORKER_FAULT, message=(
                f"no demand for step {sub.next_step} of runs {sub.run_ids} from the load node "
                f"(topic {self._demand_topic}) within {timeout:g} s")))
