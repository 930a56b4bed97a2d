"""``load_node`` (node ``load``): the stochastic demand of eqs. (18)-(19), per step.

On a ``demand_request`` from the plant (run id, seed, first step, count, steps, dt) it
draws the requested block of the episode's load realisation with a
:class:`power_sim.LoadStream` (a numpy Generator seeded with the run's seed, drawn block by
block: memory for a block, whatever the horizon), and publishes one ``load_demand`` message
per requested step, stamped with the run and the step. The same seed gives the same loads
bit for bit, in this node or in-process. A plant serving a chunk of runs (``RunBatch``)
asks with one ``batch_demand_request`` for the steps of all its runs and gets
``load_demands`` messages of ``steps_per_message`` steps x runs rows each
(:func:`batch_demand_messages`).

Parameters: ``penetration`` (λ, [-], 0.005 = 0.5 %), ``slope_max`` (m_max, [1/s],
0.002 = ±0.2 % per second), ``noise`` (``white``, ``wiener`` or ``ou``),
``noise_correlation`` and ``slope_correlation`` (``per_bus`` or ``common``: one draw shared
by every load), ``noise_hold`` [s] (the noise's sample period, a multiple of the episode's
dt; 0 = dt), ``ou_time_constant`` [s] (for ``ou``), ``deterministic`` (no noise and no
trend), ``case`` and ``profile`` (read-only; the profile, ``literal`` or ``paper``, sets
the defaults of noise, noise_correlation, slope_correlation and noise_hold, see
:mod:`power_sim.profiles`), ``trend_period`` [s] (a run without horizon, ``n_steps = 0`` in
the request: the trend of eq. (19) turns back every trend_period seconds,
:class:`power_sim.ContinuousLoad`). A change applies from the next episode on.
"""

from __future__ import annotations

from grid_tuning.nodes import common, node_parameters
from grid_tuning.ros import heartbeat

try:
    from rclpy.node import Node
except ImportError:  # pragma: no cover
    Node = object


#: The node parameters that make up the power_sim.LoadModel.
_MODEL_PARAMETERS = ("penetration", "slope_max", "noise", "ou_time_constant", "deterministic",
                     "noise_correlation", "slope_correlation", "noise_hold")
#: Those of them that are readings of the paper (defaults from the ``profile`` parameter).
_READINGS = ("noise", "noise_correlation", "slope_correlation", "noise_hold")


class LoadNode(Node):
    def __init__(self, **kwargs):
        super().__init__("load", **kwargs)
        from grid_tuning_msgs.msg import (
            BatchDemandRequest,
            DemandRequest,
            LoadDemand,
            LoadDemandBatch,
        )
        from rcl_interfaces.msg import ParameterType

        import power_sim

        self._power_sim = power_sim
        self.declare_parameter("case", "ieee14", node_parameters.descriptor(
            "case file name or path (power_sim/cases)", ParameterType.PARAMETER_STRING,
            read_only=True))
        self._case = power_sim.load_case(self.get_parameter("case").value)
        defaults = power_sim.LoadModel()
        node_parameters.accept_integers_for_doubles(
            self, ["penetration", "slope_max", "ou_time_constant", "noise_hold", "trend_period"])
        ranges = power_sim.loads.PARAMETER_RANGES
        self.declare_parameter("penetration", float(defaults.penetration),
                               node_parameters.float_descriptor(
                                   "stochastic penetration λ of every load, eq. (18) [-]",
                                   *ranges["penetration"]))
        self.declare_parameter("slope_max", float(defaults.slope_max),
                               node_parameters.float_descriptor(
                                   "bound m_max of the uniform trend slope m, eq. (19) [1/s]",
                                   *ranges["slope_max"]))
        node_parameters.declare_model_options(self, self._case, _READINGS)
        self.declare_parameter("ou_time_constant", float(defaults.tau),
                               node_parameters.float_descriptor(
                                   "correlation time of the Ornstein-Uhlenbeck noise [s]",
                                   *ranges["tau"]))
        self.declare_parameter("trend_period", 30.0, node_parameters.float_descriptor(
            "a run without horizon: seconds after which the trend of eq. (19) turns back "
            "(so the load stays within what an episode of that horizon covers) [s]",
            1e-3, 1e6))
        self.declare_parameter("deterministic", False, node_parameters.descriptor(
            "switch noise and trend off (the run stays at equilibrium)",
            ParameterType.PARAMETER_BOOL))
        node_parameters.reject_unknown_overrides(self)
        self.add_on_set_parameters_callback(self._validate)
        self._model = self._load_model()
        self.add_post_set_parameters_callback(lambda _: setattr(self, "_model",
                                                                self._load_model()))
        self._LoadDemand = LoadDemand
        self._publisher = self.create_publisher(
            LoadDemand, common.LOAD_DEMAND_TOPIC,
            common.episode_publisher_qos(common.EPISODE_BURST_DEPTH))
        self.create_subscription(DemandRequest, common.DEMAND_REQUEST_TOPIC, self._on_request,
                                 common.reliable_qos())
        self._stream: tuple[tuple, object] | None = None  # (the run's key, its LoadStream)
        self._LoadDemandBatch = LoadDemandBatch
        self._batch_publisher = self.create_publisher(
            LoadDemandBatch, common.LOAD_DEMANDS_TOPIC, common.episode_publisher_qos(64))
        self.create_subscription(BatchDemandRequest, common.BATCH_DEMAND_REQUEST_TOPIC,
                                 self._on_batch_request, common.reliable_qos())
        self._batch_streams: dict[tuple, list] = {}  # a batch's key -> its runs' streams
        self._heartbeat = heartbeat.start_heartbeat(self)
        self.get_logger().info(f"load ready: {self._model}")

    def _load_model(self, overrides: dict | None = None):
        values = {name: self.get_parameter(name).value for name in _MODEL_PARAMETERS}
        values.update({k: v for k, v in (overrides or {}).items() if k in _MODEL_PARAMETERS})
        values["tau"] = values.pop("ou_time_constant")
        model = self._power_sim.LoadModel(**values)
        # validates every value (at a step the hold is a whole multiple of)
        model.sample(self._case, seed=0, n_steps=1, dt=values["noise_hold"] or 1.0)
        return model

    def _validate(self, parameters):
        from rcl_interfaces.msg import SetParametersResult

        try:
            self._load_model({p.name: p.value for p in parameters})
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _run_stream(self, request):
        """The LoadStream of the request's run (a new run, seed or model starts a new one);
        ``n_steps = 0`` asks for a run without horizon (power_sim.ContinuousLoad)."""
        trend = float(self.get_parameter("trend_period").value)
        key = (request.run_id, request.seed, request.n_steps, request.dt, repr(self._model),
               trend if request.n_steps == 0 else None)
        if self._stream is None or self._stream[0] != key:
            if request.n_steps == 0:
                stream = self._power_sim.ContinuousLoad(
                    self._model, self._case, request.seed, request.dt, trend_period=trend)
            else:
                stream = self._model.stream(self._case, seed=request.seed,
                                            n_steps=request.n_steps, dt=request.dt)
            self._stream = (key, stream)
        return self._stream[1]

    def _on_request(self, request):
        horizon = request.n_steps if request.n_steps else self._power_sim.ContinuousLoad.UNBOUNDED
        last = min(request.first_step + request.count, horizon + 1)
        step = request.first_step
        try:
            stream = self._run_stream(request)
            while step < last:  # drawn and sent a block at a time
                _, block = stream.rows(step, min(last - step, common.DEMAND_BLOCK))
                self._publish_block(request, step, block)
                step += block.t.size
        except ValueError as exc:  # e.g. a noise_hold that is no multiple of this dt
            self.get_logger().error(f"run {request.run_id}: no demand from step {step}: {exc}")

    def _on_batch_request(self, request):
        """The steps asked for of every run of a plant's batch, in messages of
        ``steps_per_message`` steps."""
        key = (request.batch_id, tuple(request.run_ids), tuple(request.seeds),
               request.n_steps, request.dt, repr(self._model))
        try:
            streams = self._batch_streams.pop(key, None) or [
                self._model.stream(self._case, seed=seed, n_steps=request.n_steps,
                                   dt=request.dt) for seed in request.seeds]
            self._batch_streams[key] = streams  # the latest last
            while len(self._batch_streams) > 2:  # the plant's sub-batch and the next one
                self._batch_streams.pop(next(iter(self._batch_streams)))
            for msg in batch_demand_messages(self._LoadDemandBatch, request, streams):
                self._batch_publisher.publish(msg)
        except ValueError as exc:  # e.g. steps beyond the horizon, a noise_hold for another dt
            self.get_logger().error(f"batch {request.batch_id} (runs {list(request.run_ids)}): "
                                    f"no demand from step {request.first_step}: {exc}")

    def _publish_block(self, request, first: int, block) -> None:
        bus_ids = [int(b) for b in block.bus_ids]
        for row in range(block.t.size):
            sim_time = float(block.t[row])
            msg = self._LoadDemand(run_id=request.run_id, attempt=request.attempt,
                                   step=first + row, sim_time=sim_time,
                                   seed=request.seed, bus_ids=bus_ids,
                                   p=block.p[row].tolist(), q=block.q[row].tolist())
            msg.header.stamp = common.sim_stamp(sim_time)
            self._publisher.publish(msg)


def batch_demand_messages(message_type, request, streams):
    """The LoadDemandBatch messages answering ``request`` from the runs' LoadStreams:
    rows (steps, runs, load buses) flattened, ``steps_per_message`` steps each."""
    import numpy as np

    first = request.first_step
    last = min(first + request.count, request.n_steps + 1)
    if first >= last:
        return
    per_message = max(1, int(request.steps_per_message))
    # every run's rows of the request drawn in one call (the rows do not depend on how
    # they are blocked), then cut into messages: (steps, runs, buses)
    blocks = [stream.rows(first, last - first)[1] for stream in streams]
    p_all = np.stack([b.p for b in blocks], axis=1)
    q_all = np.stack([b.q for b in blocks], axis=1)
    bus_ids = [int(b) for b in blocks[0].bus_ids]
    for offset in range(0, last - first, per_message):
        step, rows = first + offset, slice(offset, offset + per_message)
        msg = message_type(batch_id=request.batch_id, run_ids=list(request.run_ids),
                           attempts=list(request.attempts), seeds=list(request.seeds),
                           first_step=step, steps=p_all[rows].shape[0], dt=request.dt,
                           bus_ids=bus_ids, p=common.float_array(p_all[rows]),
                           q=common.float_array(q_all[rows]))
        msg.header.stamp = common.sim_stamp(step * request.dt)
        yield msg


def main(argv: list[str] | None = None) -> int:
    return common.run_node(LoadNode, argv, preload=(
        "power_sim", "grid_tuning_msgs.msg", "rcl_interfaces.msg", "numpy"))


if __name__ == "__main__":
    raise SystemExit(main())
