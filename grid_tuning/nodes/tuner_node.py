"""``tuner_node`` (node ``tuner``): runs an experiment plan on the plants over ROS 2.

The runs go to every plant that sends heartbeats through the
:class:`~grid_tuning.nodes.dispatcher.EpisodeDispatcher` (a worker lost has its run
repeated elsewhere); the doe_tuner analysis then runs on the results
(:mod:`grid_tuning.experiment.pipeline`) and the outputs are written like those of
``gridtune experiment`` (:func:`grid_tuning.experiment.outputs.run_experiment_to`).
Parameters: ``config``, ``out``, ``quick``, ``workers``, ``episode_timeout``,
``discovery_timeout``, ``chunk_runs`` (runs per ``run_batch`` goal, :mod:`.chunks`).
"""

from __future__ import annotations

from grid_tuning.experiment.runs import RunFailed
from grid_tuning.nodes import common, node_parameters
from grid_tuning.nodes.dispatcher import EpisodeDispatcher

try:
    from rclpy.node import Node
except ImportError:  # pragma: no cover
    Node = object


class TunerNode(Node):
    """Declares the tuner's parameters and owns the dispatcher; the plan runs from ``main``."""

    def __init__(self, **kwargs):
        super().__init__("tuner", **kwargs)
        from grid_tuning_msgs.msg import ExperimentProgress
        from rcl_interfaces.msg import ParameterType

        self.declare_parameter("config", "", node_parameters.descriptor(
            "experiment configuration file (TOML); empty = the shipped default",
            ParameterType.PARAMETER_STRING, read_only=True))
        self.declare_parameter("out", "", node_parameters.descriptor(
            "output directory for report, figures, results.json (empty = runs/<timestamp>)",
            ParameterType.PARAMETER_STRING, read_only=True))
        self.declare_parameter("quick", False, node_parameters.descriptor(
            "run the reduced plan (2^3 screening, 3^2 surface, 10 s horizon)",
            ParameterType.PARAMETER_BOOL, read_only=True))
        self.declare_parameter("workers", 1, node_parameters.descriptor(
            "plant workers to wait for before starting", ParameterType.PARAMETER_INTEGER))
        self.declare_parameter("episode_timeout", 60.0, node_parameters.float_descriptor(
            "a worker silent this long is considered dead and its run goes elsewhere [s]",
            0.1, 3600.0))
        self.declare_parameter("heartbeat_timeout", 5.0, node_parameters.float_descriptor(
            "a worker whose plant or load node sends no heartbeat this long is not counted "
            "on (its run goes elsewhere) until it beats again [s]", 0.1, 3600.0))
        self.declare_parameter("discovery_timeout", 30.0, node_parameters.float_descriptor(
            "longest wait for the plant workers to appear, or for one to be left [s]",
            0.1, 3600.0))
        self.declare_parameter("max_attempts", 5, node_parameters.descriptor(
            "attempts of a run (repeated after a worker failure or a parameter change "
            "mid-run) before the experiment fails", ParameterType.PARAMETER_INTEGER))
        self.declare_parameter("chunk_runs", 0, node_parameters.integer_descriptor(
            "most runs sent to a worker in one run_batch goal (a free worker gets its share "
            "of what is left, so chunks shrink toward the end of a phase); 0 = one "
            "run_episode goal per run [-]", 0, 100_000))
        self.progress_publisher = self.create_publisher(
            ExperimentProgress, common.PROGRESS_TOPIC, common.reliable_qos())

    def make_dispatcher(self, executor, namespaces: set[str] | None = None,
                        episode_settings: dict[str, float] | None = None,
                        load_settings: dict[str, object] | None = None,
                        plant_settings: dict[str, object] | None = None,
                        parameter_defaults: dict[str, float] | None = None
                        ) -> EpisodeDispatcher:
        """The dispatcher over every plant that beats, or only those in ``namespaces``;
        ``episode_settings`` (e.g. ``dt``, ``t_final``) and the run's controller parameters
        over ``parameter_defaults`` (every other one) are set on a plant with each run,
        ``load_settings`` (e.g. ``penetration``, ``noise``) once on each worker's load node
        and ``plant_settings`` (e.g. ``droop_base``) once on each plant before its first run."""
        value = self.get_parameter
        return EpisodeDispatcher(
            self, executor,
            episode_timeout=float(value("episode_timeout").value),
            heartbeat_timeout=float(value("heartbeat_timeout").value),
            discovery_timeout=float(value("discovery_timeout").value),
            min_workers=int(value("workers").value),
            max_attempts=int(value("max_attempts").value),
            chunk_runs=int(value("chunk_runs").value),
            progress_publisher=self.progress_publisher, namespaces=namespaces,
            episode_settings=episode_settings, load_settings=load_settings,
            plant_settings=plant_settings, parameter_defaults=parameter_defaults)


def main(argv: list[str] | None = None) -> int:
    """Run the configured plan on the plants in the graph and write the report. Each run
    sets the plan's ``dt`` and ``t_final`` on its plant with the controller parameters, and
    each worker's load node gets the plan's load model before its first run, so nodes
    started with other values still run the plan."""
    import sys

    from grid_tuning.ros.rosenv import prepare_ros_environment

    prepare_ros_environment()
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=sys.argv if argv is None else argv)
    node = TunerNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    from grid_tuning.errors import UsageError
    from grid_tuning.experiment.config import ConfigError, load_config
    from grid_tuning.experiment.output_dir import create_output_dir
    from grid_tuning.experiment.outputs import run_experiment_to
    from grid_tuning.ros.launch import forward_signals_to_exception

    runner = None
    try:
        config = load_config(node.get_parameter("config").value or None,
                             quick=bool(node.get_parameter("quick").value))
        out = node.get_parameter("out").value
        runner = node.make_dispatcher(executor, episode_settings=common.episode_settings(config),
                                      load_settings=common.load_settings(config),
                                      plant_settings=common.plant_settings(config),
                                      parameter_defaults=common.parameter_defaults(config))
        forward_signals_to_exception()  # SIGTERM ends the plan cleanly, like Ctrl-C
        run_experiment_to(config, create_output_dir(out or None), runner,
                          log=node.get_logger().info)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    except RunFailed as exc:
        node.get_logger().error(str(exc))
        return 1
    except (ConfigError, UsageError) as exc:
        node.get_logger().error(str(exc))
        return 2
    finally:
        if runner is not None:  # its action clients before the context: Fast DDS could
            runner.destroy()    # hang at exit destroying them after it (seen in a bench)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
