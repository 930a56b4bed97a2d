"""``plant_node`` (node ``plant``): the IEEE 14-bus DAEs of power_sim on simulated time.

One integration step per load sample: for every step k the plant waits for the LoadDemand of
step k from ``load_node`` (lock step), advances its :class:`power_sim.Stepper` by dt and
publishes ``plant_state`` and ``clock``. A run's result therefore does not depend on
transport timing and equals the in-process power_sim result for the same seed bit for bit.

Parameters (all can be given with ``--ros-args -p name:=value``):

- one per tunable controller parameter of the case (``KA1 KA2 KA3 KA6 KA8`` AVR gains,
  ``R1 R2`` governor droops) with the range of power_sim's specification; changed live, a
  value takes effect at the next step and appears on ``/parameter_events``;
- ``dt`` and ``t_final`` [s]; ``case`` (read-only); these cannot change mid-episode;
  ``t_final`` must be a whole multiple of ``dt``, and a run at most ``max_steps`` steps
  (:func:`power_sim.step_count`: the check of the configuration and of ``simulate``);
  ``t_final = 0`` runs until the goal is cancelled (continuous, :mod:`.plant_live`);
- ``window`` [s]: length of the windows of the window objective (eq. (20) per window,
  published on ``window_objective``; 0 = none); a change applies from the next window;
- the case-level readings of the paper's model (:mod:`power_sim.profiles`), also fixed
  during an episode: ``droop_base`` (``machine``, ``system`` or ``inverse``: the base of
  the R values), ``governor<bus>`` (``governor1``, ``governor2``: that governor in
  service; false holds its mechanical power at Pm0) and ``load_p_exponent``,
  ``load_q_exponent`` (the loads' voltage exponents, [0, 6]; 0 constant power), with
  defaults from the read-only ``profile`` (``literal`` or ``paper``);
- ``demand_timeout`` [s]: a sample missing that long ends the episode with an error naming
  the load node and the step (never silently reused data);
- ``retune_setpoints``: what a live change of a gain does to the AVR reference: ``keep``
  (VREF unchanged, so the equilibrium voltage moves with the gain) or ``reschedule`` (the
  VREF a reset with the new gain computes: the scheduled voltage is held, the change is
  bumpless; what ``gridtune tune-live`` uses);
- ``step_period`` [s]: wall-clock pacing of the steps (0 = as fast as possible; dt = real
  time); a change applies at once.

Serves the ``run_episode`` action (grid_tuning_msgs/action/RunEpisode, :mod:`.plant_episode`):
reset to the initial equilibrium with the parameters and seed given, run to the horizon
reporting progress, return the objective of eq. (20), also published on ``run_objective``;
and ``run_batch`` (:mod:`.plant_batch`): a chunk of runs integrated together.
"""

from __future__ import annotations

from grid_tuning.nodes import common, node_parameters, plant_batch, plant_episode, plant_parameters
from grid_tuning.ros import heartbeat
from power_sim import profiles

try:  # rclpy only in this glue layer; the module still imports for documentation tools
    from rclpy.node import Node
except ImportError:  # pragma: no cover - ROS is part of the project's environment
    Node = object


#: How long [s] a finished episode's result is kept for a client that has not fetched it.
RESULT_TIMEOUT = 2


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__("plant", **kwargs)
        from rcl_interfaces.msg import ParameterType

        import power_sim

        self._power_sim = power_sim
        self.declare_parameter("case", "ieee14", node_parameters.descriptor(
            "case file name or path of the simulated network (power_sim/cases)",
            ParameterType.PARAMETER_STRING, read_only=True))
        self._file_case = power_sim.load_case(self.get_parameter("case").value)
        self._readings = profiles.case_option_names(self._file_case)
        node_parameters.declare_model_options(self, self._file_case, self._readings)
        self._case = self._case_with_readings()
        self._specs = self._case.controller_parameters()
        self._bus_ids = [int(b) for b in self._case.bus_ids]
        self._machine_buses = [int(b) for b in self._case.machine_buses]
        plant_parameters.declare(self, self._specs)
        plant_batch.declare_parameters(self)
        node_parameters.reject_unknown_overrides(self)
        if self.get_parameter("retune_setpoints").value not in power_sim.SETPOINT_RULES:
            raise ValueError(f"retune_setpoints = {self.get_parameter('retune_setpoints').value!r}"
                             f" is not one of {', '.join(power_sim.SETPOINT_RULES)}")
        self._step_count()  # the start-up values (-p dt:=... -p t_final:=...) are checked too
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._stepper = power_sim.Stepper(self._case, self._controller_values(),
                                          dt=self.get_parameter("dt").value)
        from grid_tuning_msgs.msg import RunObjective
        from std_msgs.msg import String

        self._objective_pub = self.create_publisher(RunObjective, common.RUN_OBJECTIVE_TOPIC,
                                                    common.episode_publisher_qos())
        # What resimulation and re-analysis need to rebuild this model: latched, so a
        # recorder started later still records it.
        self._info_pub = self.create_publisher(String, common.PLANT_INFO_TOPIC,
                                               common.latched_qos())
        self._episodes = plant_episode.EpisodeServer(self, RESULT_TIMEOUT)
        self._publish_info()
        self._batch = plant_batch.BatchServer(self, RESULT_TIMEOUT)
        self._heartbeat = heartbeat.start_heartbeat(self)
        self.get_logger().info(
            f"plant ready: case {self._case.name}, machines at buses "
            f"{[int(b) for b in self._case.machine_buses]}, parameters "
            + ", ".join(f"{k}={v:g}" for k, v in self._controller_values().items()))

    # -- parameters ---------------------------------------------------------------------
    def _case_with_readings(self, changed: dict | None = None):
        from power_sim import profiles

        values = {n: self.get_parameter(n).value for n in self._readings}
        return profiles.apply_case(self._file_case, {**values, **(changed or {})})

    def _publish_info(self) -> None:
        import json

        from std_msgs.msg import String

        episode = self._episodes.current
        self._info_pub.publish(String(data=json.dumps({
            "node": self.get_fully_qualified_name(), "case": self._case.name,
            "case_path": str(self._case.path), "case_sha256": self._case.digest,
            "profile": self.get_parameter("profile").value,
            "options": dict(self._case.model_options),
            "retune_setpoints": self.get_parameter("retune_setpoints").value,
            # from which step of which run this holds (a recorder may receive this message
            # after later states: resimulation goes by step, not by arrival)
            "run_id": None if episode is None else episode.run_id,
            "from_step": 0 if episode is None else episode.next_step},
            sort_keys=True)))

    def _step_count(self, changed: dict | None = None) -> int:
        """The steps of an episode with the current grid parameters (or ``changed``)."""
        return plant_parameters.step_count(self._value, changed)

    def _value(self, name: str):
        return self.get_parameter(name).value

    def _controller_values(self) -> dict[str, float]:
        return {name: float(self.get_parameter(name).value) for name in self._specs}

    def _validate_parameters(self, parameters):
        from rcl_interfaces.msg import SetParametersResult

        running = self._batch.describe() if self._batch.busy else self._episodes.describe()
        reason = plant_parameters.refusal(
            parameters, value=self._value, case=self._case, specs=self._specs,
            file_case=self._file_case, readings=self._readings, running=running)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply_parameters(self, parameters):
        readings = {p.name: p.value for p in parameters if p.name in self._readings}
        if readings:  # between episodes: the model is rebuilt with the new readings
            self._case = self._case_with_readings(readings)
            self._stepper = self._power_sim.Stepper(self._case, self._controller_values(),
                                                    dt=self.get_parameter("dt").value)
            self.get_logger().info("model readings from the next episode: " + ", ".join(
                f"{k}={v}" for k, v in self._case.model_options.items()))
            self._publish_info()
        names = {p.name for p in parameters}
        self._episodes.settings_changed(names)
        if "retune_setpoints" in names:
            self._publish_info()
        changed = {p.name: float(p.value) for p in parameters if p.name in self._specs}
        if not changed:
            return
        values = ", ".join(f"{k}={v:g} pu" for k, v in changed.items())
        if self._batch.busy:
            self._batch.parameters_changed(changed)
        elif self._episodes.current is not None:
            self._episodes.controllers_changed(changed, values)
        else:
            self.get_logger().info(f"{values} from the next episode")

    # -- episodes -----------------------------------------------------------------------
    def episode_running(self) -> bool:
        """A single episode (run_episode) is in progress."""
        return self._episodes.current is not None

    def publish_objective(self, msg) -> None:
        self._objective_pub.publish(msg)


def main(argv: list[str] | None = None) -> int:
    return common.run_node(PlantNode, argv, preload=(
        "grid_tuning_msgs.msg", "rosgraph_msgs.msg", "std_msgs.msg", "rcl_interfaces.msg"))


if __name__ == "__main__":
    raise SystemExit(main())
