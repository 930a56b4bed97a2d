"""What the nodes share: topic names, QoS profiles, ``main`` plumbing, and which settings of
an experiment plan go to the plant and load nodes (their parameter declarations and checks:
:mod:`.node_parameters`; their heartbeats: :mod:`grid_tuning.ros.heartbeat`)."""

from __future__ import annotations

import re
import sys
from collections.abc import Callable

from grid_tuning.ros.lifeline import exit_with_parent
from grid_tuning.ros.profiling import dump_profile, start_profile
from grid_tuning.ros.rosenv import prepare_ros_environment, rcl_error_type, ros_start_error

# Relative names: a worker's nodes resolve them under its namespace (/worker_0/plant_state).
PLANT_STATE_TOPIC = "plant_state"
LOAD_DEMAND_TOPIC = "load_demand"
DEMAND_REQUEST_TOPIC = "demand_request"
RUN_OBJECTIVE_TOPIC = "run_objective"
WINDOW_OBJECTIVE_TOPIC = "window_objective"
CLOCK_TOPIC = "clock"
PLANT_INFO_TOPIC = "plant_info"  # latched JSON: the case and readings a plant simulates
PROGRESS_TOPIC = "experiment_progress"
EPISODE_ACTION = "run_episode"
# A plant's chunks of runs (RunBatch): the batched demand and states, one message per block
# of steps for every run of a sub-batch (grid_tuning.nodes.plant_batch).
BATCH_ACTION = "run_batch"
BATCH_DEMAND_REQUEST_TOPIC = "batch_demand_request"
LOAD_DEMANDS_TOPIC = "load_demands"
PLANT_STATES_TOPIC = "plant_states"

#: The plant asks for its load samples in blocks of this many steps (a whole 30 s episode
#: at dt = 0.2 s is one block), the next block when half of the last one is used.
DEMAND_BLOCK = 256
#: A block is sent in one burst; the history must hold more than one block (the next is
#: asked for before the last is used up) so reliable delivery never drops one.
EPISODE_BURST_DEPTH = 4096


def episode_settings(config) -> dict[str, float]:
    """The plan's plant parameters (of an ExperimentConfig), set on a plant with every run."""
    return {"dt": config.dt, "t_final": config.t_final}


def parameter_defaults(config) -> dict[str, float]:
    """Every controller parameter of the plan's case at the value a run has unless its
    design point sets it (the case's own values under the plan's readings), so a goal
    carries the full set of its design point."""
    case, _, _ = config.model_setup()
    return {name: float(value) for name, value in case.default_parameters().items()}


def load_settings(config) -> dict[str, object]:
    """The plan's load-node parameters (eqs. (18)-(19) with the load-level readings of
    [model]: noise, noise_correlation, slope_correlation, noise_hold), set on each
    worker's load node."""
    from power_sim import profiles

    load = config.load
    return {"penetration": load["penetration"], "slope_max": load["slope_max"],
            "ou_time_constant": load["ou_time_constant"], "deterministic": False,
            **profiles.load_options(config.model_values)}


def plant_settings(config) -> dict[str, object]:
    """The plan's case-level readings of [model] (droop_base, the loads' voltage exponents,
    governor<bus>) and its step limit (simulation.max_steps, an integer), set on each
    worker's plant before its first run (they cannot travel with a run: a goal carries the
    controller parameters, doubles)."""
    from power_sim import profiles

    return {**profiles.case_options(config.model_values), "max_steps": config.max_steps}


def float_array(values):
    """``values`` (a numpy array) as the ``array.array('d')`` a float64[] field of a message
    keeps: assigned as is, where a list or an ndarray is converted element by element
    (measured: 14x slower for a 22 000-value field)."""
    import array

    import numpy as np

    out = array.array("d")
    out.frombytes(memoryview(np.ascontiguousarray(values, dtype=np.float64)).cast("B"))
    return out


def reliable_qos(depth: int = 100):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)


def episode_publisher_qos(depth: int = 100):
    """What the plant and load nodes publish an episode's messages with: reliable, and
    transient local, so a reader that matches the writer late (discovery is pairwise: a
    recorder seen in the graph may not be matched by this writer yet; a restarted node's
    new writers are matched after it has begun) still gets the last ``depth`` samples. The
    recorder subscribes transient local when every publisher is; the nodes' own
    subscriptions stay volatile (a restarted node never acts on old samples)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def latched_qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def sim_stamp(sim_time: float):
    """builtin_interfaces/Time of a simulated time [s] (rounded to the nanosecond)."""
    from builtin_interfaces.msg import Time

    seconds, nanoseconds = divmod(int(round(sim_time * 1e9)), 1_000_000_000)
    return Time(sec=seconds, nanosec=nanoseconds)


def make_executor(context=None):
    """The executor of a node process: rclpy's SingleThreadedExecutor, or its C++
    EventsExecutor with ``GRIDTUNE_EXECUTOR=events``.

    The EventsExecutor has about half the per-message overhead, but it is experimental in
    rclpy, and under it plants died of SIGSEGV (twice in three benchmark experiments that
    sent one goal per run, and ``gridtune episode``'s plant once on Ctrl-C), most likely
    in goal expiry. Chunks send one message per block of steps, so its speed matters
    little now: safety first."""
    import os

    from rclpy.executors import SingleThreadedExecutor

    if os.environ.get("GRIDTUNE_EXECUTOR", "single") != "events":
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor

    try:
        return EventsExecutor(context=context)
    except OSError:  # it enables faulthandler, which needs a real stderr file descriptor
        return SingleThreadedExecutor(context=context)


def rcl_message(exc: Exception) -> str:
    """rcl's error without the C source locations (``, at /project/src/...``)."""
    text = re.sub(r", at /\S+:\d+", "", str(exc))
    return text.replace("failed to initialize rcl: ", "")


def run_node(make_node: Callable[..., object], argv: list[str] | None = None, *,
             preload: tuple[str, ...] = ()) -> int:
    """The body of every node's ``main()``: init, spin, shut down cleanly on Ctrl-C/SIGTERM.

    ``--ros-args`` (``-p name:=value``, ``-r __ns:=/worker_0``, ``--params-file``) are parsed
    by rclpy itself. A bad parameter value, type or name ends the node with exit status 2
    and one line naming it. ``preload``: modules the node needs, imported before the start
    gate (:mod:`grid_tuning.ros.start_gate`), so that they load while the launcher watches
    the domain.
    """
    import importlib

    from grid_tuning.ros.start_gate import wait_at_gate

    prepare_ros_environment()
    exit_with_parent()  # started by a launcher: end with it, even after its kill -9
    import rclpy
    from rclpy.exceptions import (
        InvalidParameterTypeException,
        InvalidParameterValueException,
    )
    from rclpy.executors import ExternalShutdownException

    for module in preload:
        importlib.import_module(module)
    wait_at_gate()  # not in the domain before the launcher says so
    argv = sys.argv if argv is None else argv
    # PlantNode -> plant_node, the executable's name
    executable = re.sub(r"(?<!^)(?=[A-Z])", "_", getattr(make_node, "__name__", "node")).lower()
    try:
        rclpy.init(args=argv)
    except RuntimeError as exc:  # rclpy's RCLError: a params file missing or malformed ...
        print(f"{executable}: error: {ros_start_error(exc)}", file=sys.stderr)
        return 2
    node = None
    profiler = start_profile()
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        # spin_once in a loop: EventsExecutor.spin() is known to run no callbacks in this
        # build (ros2-on-pypi notes); spin_once works with both executors.
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, InvalidParameterTypeException, InvalidParameterValueException) as exc:
        print(f"{executable}: error: {exc}", file=sys.stderr)
        return 2
    except rcl_error_type() as exc:  # e.g. DDS Security asked of a build without it
        print(f"{executable}: error: {ros_start_error(exc)}", file=sys.stderr)
        return 2
    finally:
        if profiler is not None:
            dump_profile(profiler, node.get_fully_qualified_name() if node else executable)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0

