"""The plant's ROS parameters: their declarations with ranges, the time grid they make,
and the rules a change must pass (the on-set callback's reasons).

The parameters themselves are documented in :mod:`grid_tuning.nodes.plant_node`. A change
is refused, with a reason naming the parameter, when it would make an invalid time grid or
window length, when a grid parameter or a model reading would change under a running
episode or batch, or when a controller parameter leaves power_sim's range.
"""

from __future__ import annotations

from collections.abc import Callable

import power_sim
from grid_tuning.nodes import node_parameters, plant_live
from power_sim import grid, profiles

#: The parameters that make the time grid of an episode (power_sim.step_count).
GRID_PARAMETERS = ("dt", "t_final", "max_steps")


def declare(node, specs) -> None:
    """Declare the plant's parameters on ``node``: one per controller parameter of
    ``specs`` (power_sim's ranges), the time grid, windows, timeouts, pacing and the
    retuning rule."""
    from rcl_interfaces.msg import ParameterType

    node_parameters.accept_integers_for_doubles(
        node, [*specs, "dt", "t_final", "demand_timeout", "step_period", "window"])
    for name, spec in specs.items():
        node.declare_parameter(name, float(spec.default), node_parameters.float_descriptor(
            f"{spec.description} [{spec.unit}]", spec.low, spec.high))
    node.declare_parameter("dt", 0.2, node_parameters.float_descriptor(
        "integration step of the implicit trapezoidal rule [s]", *grid.DT_RANGE))
    node.declare_parameter("t_final", 30.0, node_parameters.float_descriptor(
        "horizon of an episode, a whole multiple of dt; 0 = run until the goal is "
        "cancelled [s]", 0.0, grid.T_FINAL_RANGE[1]))
    node.declare_parameter("max_steps", grid.MAX_STEPS, node_parameters.integer_descriptor(
        "most steps t_final / dt of an episode (every state is kept) [-]",
        *grid.MAX_STEPS_RANGE))
    node.declare_parameter("window", 0.0, node_parameters.float_descriptor(
        "length of the windows of the window objective (eq. (20) per window on "
        "window_objective; a whole multiple of dt; 0 = none) [s]", 0.0, 86400.0))
    node.declare_parameter("demand_timeout", 10.0, node_parameters.float_descriptor(
        "longest wait for a load sample before the episode fails [s]", 0.01, 3600.0))
    node.declare_parameter("step_period", 0.0, node_parameters.float_descriptor(
        "wall-clock time per step, for live demos and retuning (0 = as fast as possible) "
        "[s]", 0.0, 10.0))
    node.declare_parameter("retune_setpoints", "keep", node_parameters.descriptor(
        "what a live change of a gain does to the AVR reference: keep (VREF unchanged, "
        "the voltage moves) or reschedule (VREF for the scheduled voltage under the new "
        "gain: bumpless)", ParameterType.PARAMETER_STRING,
        additional_constraints="one of: " + ", ".join(power_sim.SETPOINT_RULES)))


def step_count(value: Callable[[str], object], changed: dict | None = None) -> int:
    """The steps of an episode with the current ``dt``, ``t_final``, ``max_steps``
    (``value(name)``, or the ``changed`` ones), 0 for ``t_final = 0``; a ValueError
    naming them."""
    values = {n: value(n) for n in GRID_PARAMETERS}
    values.update(changed or {})
    if values["t_final"] == 0:  # a run without horizon (continuous)
        grid.check_range("dt", values["dt"], grid.DT_RANGE)
        return 0
    return grid.step_count(values["t_final"], values["dt"], max_steps=values["max_steps"],
                           raise_limit="the plant's parameter max_steps "
                           "(-p max_steps:=N)")


def refusal(parameters, *, value: Callable[[str], object], case, specs, file_case,
            readings: list[str], running: str | None) -> str | None:
    """Why the plant refuses the change to ``parameters`` (rclpy Parameters), or None.

    ``value(name)``: a parameter's current value; ``case``: the model in force (its
    controller parameters' ranges), ``specs``: the names of those the plant declared;
    ``file_case`` and ``readings``: the case as loaded and its model readings; ``running``:
    what is running (``"episode 3 is running (step 7 of 150)"``, a batch's description) or
    None between episodes."""
    grid_changes = {p.name: p.value for p in parameters if p.name in GRID_PARAMETERS}
    # a new dt or t_final must make a valid grid; a new max_steps alone is checked by
    # the next episode (a plan lowering it sets its own dt and t_final with each run)
    if set(grid_changes) - {"max_steps"} and running is None:
        try:
            step_count(value, grid_changes)
        except ValueError as exc:
            return str(exc)
    try:  # the window objective's length must hold whole steps
        incoming = {p.name: p.value for p in parameters}
        plant_live.window_steps(float(incoming.get("window", value("window"))),
                                float(incoming.get("dt", value("dt"))))
    except ValueError as exc:
        return str(exc)
    for parameter in parameters:
        if parameter.name in (*GRID_PARAMETERS, *readings) and running is not None:
            return f"{parameter.name} cannot change while {running}; set it between episodes"
        if parameter.name in specs:
            try:
                case.validate_parameters({parameter.name: float(parameter.value)})
            except (TypeError, ValueError) as exc:
                return str(exc)
        if (parameter.name == "retune_setpoints"
                and parameter.value not in power_sim.SETPOINT_RULES):
            return (f"retune_setpoints = {parameter.value!r} is not one of "
                    + ", ".join(power_sim.SETPOINT_RULES))
        if parameter.name in readings:
            try:
                profiles.check_option(parameter.name, parameter.value, file_case)
            except ValueError as exc:
                return str(exc)
    return None


def set_from_goal(node, names, values) -> str | None:
    """A goal's parameters set as ``node``'s ROS parameters (the same validation,
    /parameter_events), atomically: all of them or none, one log line (rclpy's logger
    inspects the caller's source, about a millisecond a line). Why not, or None."""
    from rclpy.parameter import Parameter

    if not (names or values):
        return None
    if len(names) != len(values):
        return f"{len(names)} parameter names but {len(values)} values"
    unknown = [n for n in names if not node.has_parameter(n)]
    if unknown:
        return (f"unknown parameter {', '.join(unknown)}; the plant's parameters: "
                + ", ".join(node.list_parameters([], 0).names))
    result = node.set_parameters_atomically([
        Parameter(n, Parameter.Type.DOUBLE, float(v)) for n, v in zip(names, values, strict=True)])
    return None if result.successful else result.reason
