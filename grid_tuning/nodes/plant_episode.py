"""The plant's ``run_episode`` action (grid_tuning_msgs/action/RunEpisode): one run stepped
in lock step with the load node, one ``load_demand`` sample in and one ``plant_state`` out
per step.

A goal resets the plant's :class:`power_sim.Stepper` to the initial equilibrium with the
goal's parameters and seed, asks the load node for blocks of samples
(``demand_request``), integrates each step whose sample is here, publishes its state (and
``clock``, and the window objectives when ``window`` > 0), and returns the objective of
eq. (20), also published on ``run_objective``. Paced by ``step_period`` (wall time per step)
or unpaced; controller parameters changed meanwhile are in force from the next step; a
sample missing for ``demand_timeout`` ends the run as the worker's fault. ``t_final = 0``
runs until the goal is cancelled (continuous, :mod:`.plant_live`).
"""

from __future__ import annotations

import time

import power_sim
from grid_tuning.nodes import common, plant_live, plant_parameters
from grid_tuning.nodes.episode import Episode, objective_message

try:  # rclpy only in this glue layer; the module still imports for documentation tools
    from grid_tuning_msgs.action import RunEpisode
    from rclpy.action import ActionServer, CancelResponse, GoalResponse

    #: Why an episode failed (RunEpisode.Result.failure): the run's own fault, or the worker's
    RUN_FAULT, WORKER_FAULT = RunEpisode.Result.FAILURE_RUN, RunEpisode.Result.FAILURE_WORKER
except ImportError:  # pragma: no cover - ROS is part of the project's environment
    RunEpisode = None


#: Unpaced, this many steps are integrated per executor turn: fewer turns (each rebuilds
#: the wait set) while parameter requests still get served within a few milliseconds.
STEPS_PER_TURN = 10
#: A sample this overdue [s] is asked for again (the first request may precede discovery).
REQUEST_RETRY = 0.5
#: Action feedback (progress, and the client's sign of life) at most this often [s] of wall
#: time, and at the last step: every client wakes for each one, and an unpaced episode
#: takes a few tens of milliseconds.
FEEDBACK_PERIOD = 0.25


class EpisodeServer:
    """``run_episode`` on ``plant`` (a PlantNode: its case, stepper, parameters and
    logger)."""

    def __init__(self, plant, result_timeout: float):
        from grid_tuning_msgs.msg import (
            DemandRequest,
            LoadDemand,
            PlantState,
            RunObjective,
            WindowObjective,
        )
        from rosgraph_msgs.msg import Clock

        self._plant = plant
        self._msgs = (PlantState, RunObjective, DemandRequest, Clock)
        self._window_class = WindowObjective
        #: The episode in progress (None between episodes).
        self.current: Episode | None = None
        self._windows = None  # a power_sim.WindowObjective while a run has windows
        self._window_pub = plant.create_publisher(
            WindowObjective, common.WINDOW_OBJECTIVE_TOPIC, common.episode_publisher_qos())
        self._state_pub = plant.create_publisher(
            PlantState, common.PLANT_STATE_TOPIC,
            common.episode_publisher_qos(common.EPISODE_BURST_DEPTH))
        self._request_pub = plant.create_publisher(DemandRequest, common.DEMAND_REQUEST_TOPIC,
                                                   common.episode_publisher_qos())
        self._clock_pub = plant.create_publisher(Clock, common.CLOCK_TOPIC, 10)
        plant.create_subscription(LoadDemand, common.LOAD_DEMAND_TOPIC, self._on_demand,
                                  common.reliable_qos(common.EPISODE_BURST_DEPTH))
        self._demand_topic = plant.resolve_topic_name(common.LOAD_DEMAND_TOPIC)
        # A finished goal stays in every status message for result_timeout (rclpy: 10 s),
        # so at tens of milliseconds a run each status message (published on every goal
        # state change, read by every client) listed hundreds of goals: quadratic work.
        # Clients ask for the result when the goal is accepted, long before it ends.
        self._action = ActionServer(
            plant, RunEpisode, common.EPISODE_ACTION, execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            result_timeout=result_timeout)
        self._watchdog = plant.create_timer(0.05, self._check_timeout)

    def describe(self) -> str | None:
        """What runs (for a refusal), or None between episodes."""
        episode = self.current
        if episode is None:
            return None
        return (f"episode {episode.run_id} is running (step {episode.next_step - 1} of "
                f"{episode.n_steps})")

    def settings_changed(self, names: set[str]) -> None:
        """``window`` or ``step_period`` were set: they apply to the running episode."""
        episode = self.current
        if episode is not None and "window" in names:
            self._reset_windows(episode, keep_current=True)
        if episode is not None and "step_period" in names:
            self._start_pacing(episode)

    def controllers_changed(self, changed: dict[str, float], text: str) -> None:
        """Live retuning of the running episode: in force from the next step
        (power_sim.Stepper semantics)."""
        episode = self.current
        self._plant._stepper.set_parameters(
            changed, setpoints=self._plant.get_parameter("retune_setpoints").value)
        if self._windows is not None:
            self._windows.note_change(episode.next_step, changed)
        self._plant.get_logger().info(f"run {episode.run_id}: {text} from step "
                                      f"{episode.next_step}")

    def _on_goal(self, goal):
        if self._plant._batch.busy:
            self._plant.get_logger().warning(
                f"rejected run {goal.run_id}: {self._plant._batch.describe()}")
            return GoalResponse.REJECT
        if self.current is not None:
            self._plant.get_logger().warning(
                f"rejected run {goal.run_id}: run {self.current.run_id} is in progress")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def _execute(self, goal_handle):
        goal = goal_handle.request
        if self.current is not None or self._plant._batch.busy:
            goal_handle.abort()
            return RunEpisode.Result(success=False, failure=WORKER_FAULT,
                                     message="another episode is running")
        reason = plant_parameters.set_from_goal(self._plant, goal.parameter_names,
                                                goal.parameter_values)
        if reason is not None:
            goal_handle.abort()
            return RunEpisode.Result(success=False, failure=RUN_FAULT,
                                     message=f"parameters refused: {reason}")
        dt = float(self._plant.get_parameter("dt").value)
        t_final = float(self._plant.get_parameter("t_final").value)
        try:
            n_steps = self._plant._step_count()
        except ValueError as exc:  # max_steps lowered below the grid since it was set
            goal_handle.abort()
            return RunEpisode.Result(success=False, failure=RUN_FAULT,
                                     message=f"parameters refused: {exc}")
        parameters = self._plant._controller_values()
        self._plant._stepper.reset(parameters, dt=dt)  # the exact equilibrium for these gains
        episode = Episode(run_id=goal.run_id, attempt=goal.attempt, seed=goal.seed,
                          n_steps=n_steps, dt=dt,
                          t_final=t_final, goal_handle=goal_handle,
                          future=self._make_future(), parameters=parameters)
        self.current = episode
        self._reset_windows(episode)  # new windows, or None without a window length
        self._record_and_publish(episode, self._plant._stepper.state)
        self._request_samples(episode)
        self._start_pacing(episode)
        result = await episode.future
        if episode.pacing_timer is not None:  # this episode's (another may have begun)
            self._plant.destroy_timer(episode.pacing_timer)
            episode.pacing_timer = None
        # (_finish, which set the result, freed the episode and its windows already)
        if result.success:
            goal_handle.succeed()
        elif goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def _start_pacing(self, episode: Episode) -> None:
        """(Re)start ``episode``'s pacing timer at step_period (none when it is 0). The
        timer steps that episode only: one that ended early may still be awaiting its
        coroutine's turn while the next one runs."""
        if episode.pacing_timer is not None:
            self._plant.destroy_timer(episode.pacing_timer)
            episode.pacing_timer = None
        period = float(self._plant.get_parameter("step_period").value)
        if period > 0.0:
            episode.pacing_timer = self._plant.create_timer(
                period, lambda: self._advance() if self.current is episode else None)
        elif episode.next_step in episode.samples:
            self._schedule_advance()

    def _reset_windows(self, episode: Episode, *, keep_current: bool = False) -> None:
        """Windows of the parameter ``window`` from the current state (at a run's start,
        or when windows are switched on mid-run); a new length of running windows applies
        from the next window."""
        steps = plant_live.window_steps(float(self._plant.get_parameter("window").value),
                                        episode.dt)
        if steps == 0:
            self._windows = None
        elif keep_current and self._windows is not None:
            self._windows.set_steps(steps)
        else:
            state = self._plant._stepper.state
            self._windows = power_sim.WindowObjective(self._plant._case, steps)
            self._windows.start(episode.next_step - 1, (episode.next_step - 1) * episode.dt,
                                state.vt, state.omega, self._plant._stepper.params)

    def _make_future(self):
        from rclpy.task import Future

        return Future()

    def _on_demand(self, msg):
        episode = self.current
        if episode is None or (msg.run_id, msg.attempt) != (episode.run_id, episode.attempt):
            return  # a late sample of an ended run or attempt, or of another plant's run
        if not episode.take_sample(msg.step, msg.p, msg.q):
            self._plant.get_logger().warning(
                f"run {msg.run_id}: unexpected demand sample for step {msg.step}")
            return
        if episode.pacing_timer is None and msg.step == episode.next_step:
            self._schedule_advance()

    def _schedule_advance(self):
        """Run :meth:`_advance` on the next executor turn, after what is already ready
        (parameter requests are served between turns). A task, not a guard condition:
        the EventsExecutor has no guard conditions."""
        self._plant.executor.create_task(self._advance)

    def _advance(self):
        """Integrate the steps whose samples are here: one per call when paced, else up to
        STEPS_PER_TURN before handing the executor back (parameter requests are served
        between turns, and take effect at the next step integrated after them)."""
        episode = self.current
        if episode is None or episode.future.done():
            return
        if episode.goal_handle.is_cancel_requested:
            self._finish(episode, success=False, message="cancelled",
                         failure=WORKER_FAULT)
            return
        budget = 1 if episode.pacing_timer is not None else STEPS_PER_TURN
        while budget and episode.next_step in episode.samples:
            budget -= 1
            try:
                now = self._plant._stepper.step(*episode.samples.pop(episode.next_step))
            except Exception as exc:  # power_sim.ConvergenceError and bad data alike
                self._finish(episode, success=False,
                             message=f"step {episode.next_step} failed: {exc}",
                             failure=RUN_FAULT)
                return
            episode.next_step += 1
            episode.last_progress = time.monotonic()
            self._record_and_publish(episode, now)
            if episode.next_step > episode.n_steps and not episode.continuous:
                self._finish(episode, success=True, message="")
                return
            if episode.wants_next_block(common.DEMAND_BLOCK):
                self._request_samples(episode, episode.requested_until)
        if episode.pacing_timer is None and episode.next_step in episode.samples:
            self._schedule_advance()

    def _record_and_publish(self, episode: Episode, now):
        """Publish the state ``now`` (a power_sim.StepState) after the step just taken, and
        keep what the objective needs."""
        PlantState, _, _, Clock = self._msgs
        step = episode.next_step - 1
        sim_time = step * episode.dt
        stamp = common.sim_stamp(sim_time)
        names = list(self._plant._specs)
        values = self._plant._stepper.params
        episode.note_parameters(step, values)
        msg = PlantState(
            run_id=episode.run_id, attempt=episode.attempt, step=step, sim_time=sim_time,
            bus_ids=self._plant._bus_ids, vm=now.vm.tolist(), va=now.va.tolist(),
            machine_bus_ids=self._plant._machine_buses, vt=now.vt.tolist(),
            omega=now.omega.tolist(), efd=now.efd.tolist(), pm=now.pm.tolist(),
            parameter_names=names, parameter_values=[float(values[n]) for n in names])
        msg.header.stamp = stamp
        self._state_pub.publish(msg)
        if self._clock_pub.get_subscription_count():  # sim time for whoever uses it
            self._clock_pub.publish(Clock(clock=stamp))
        episode.keep(sim_time, now.vt, now.omega)
        if step > 0 and self._windows is not None:
            window = self._windows.add(step, sim_time, now.vt, now.omega)
            if window is not None:
                self._window_pub.publish(plant_live.window_message(
                    self._window_class, window, run_id=episode.run_id, seed=episode.seed,
                    bus_ids=self._plant._machine_buses, stamp=stamp))
        wall = time.monotonic()
        if step > 0 and (step == episode.n_steps
                         or wall - episode.last_feedback >= FEEDBACK_PERIOD):
            episode.last_feedback = wall
            episode.goal_handle.publish_feedback(RunEpisode.Feedback(
                step=step, steps_total=episode.n_steps, sim_time=sim_time))

    def _finish(self, episode: Episode, *, success: bool, message: str, failure: int = 0):
        if episode.continuous and message == "cancelled":
            message = episode.stopped_message()
        result = RunEpisode.Result(success=success, message=message, failure=failure)
        if success:
            result.objective = objective_message(episode, self._plant._case, self._msgs[1],
                                                 self._plant._stepper.reduced_steps)
            if episode.changed_step:
                result.message = (f"parameters changed from step {episode.changed_step}: "
                                  f"{episode.changed} pu")
            self._plant.publish_objective(result.objective)
            self._plant.get_logger().info(
                f"run {episode.run_id} (seed {episode.seed}): f = "
                f"{result.objective.objective:.6g} pu*s over {episode.t_final:g} s")
        else:
            self._plant.get_logger().error(f"run {episode.run_id} (seed {episode.seed}): {message}")
        if self.current is episode:  # free at once: the next goal must not be refused
            self.current = None          # while this coroutine waits for its next turn
            self._windows = None
        episode.future.set_result(result)

    def _request_samples(self, episode: Episode, first: int | None = None) -> None:
        """Ask the load node for the next block of samples (from ``first``, default the
        next step), once it can hear us.

        Blocks of :data:`common.DEMAND_BLOCK` steps, the next one asked for when half of
        the last is used: the load node draws them as asked, so neither node holds a long
        horizon at once. A request sent before discovery has matched the two nodes would
        be lost, so it waits for the match; and it is repeated while the next sample is
        overdue (the load node answers again, the plant ignores samples it already has).
        """
        if (self._request_pub.get_subscription_count() == 0
                or self._plant.count_publishers(self._demand_topic) == 0):
            return
        first = episode.next_step if first is None else first
        count = episode.block(first, common.DEMAND_BLOCK)
        self._request_pub.publish(self._msgs[2](
            run_id=episode.run_id, attempt=episode.attempt, seed=episode.seed,
            first_step=first, count=count, n_steps=episode.n_steps, dt=episode.dt))
        episode.requested_until = max(episode.requested_until, first + count)
        episode.requested_at = time.monotonic()

    def _check_timeout(self):
        episode = self.current
        if episode is None or episode.future.done():
            return
        now = time.monotonic()
        if (episode.next_step not in episode.samples
                and now - max(episode.requested_at, episode.last_progress) > REQUEST_RETRY):
            self._request_samples(episode)
        timeout = float(self._plant.get_parameter("demand_timeout").value)
        waited = now - episode.last_progress
        if waited > timeout:
            load = self._plant.get_namespace().rstrip("/") + "/load"
            self._finish(episode, success=False, message=(
                f"no demand sample for step {episode.next_step} of run {episode.run_id} "
                f"from the load node (topic {self._demand_topic}, expected from {load}) "
                f"within {timeout:g} s"), failure=WORKER_FAULT)
