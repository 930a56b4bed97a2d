"""How the nodes declare and check their ROS parameters: descriptors with ranges (as
``ros2 param describe`` shows them), integers accepted for doubles, the paper's model
options, and overrides for parameters a node does not have."""

from __future__ import annotations

import sys


def float_descriptor(description: str, low: float, high: float, *, read_only: bool = False):
    """A double parameter with a continuous range (step 0: no snapping to a grid)."""
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType

    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE, description=description, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=float(low), to_value=float(high),
                                                 step=0.0)])


def integer_descriptor(description: str, low: int, high: int, *, read_only: bool = False):
    """An integer parameter with a range (step 1)."""
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, ParameterType

    return ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER, description=description, read_only=read_only,
        integer_range=[IntegerRange(from_value=int(low), to_value=int(high), step=1)])


def descriptor(description: str, type_: int, *, read_only: bool = False,
               additional_constraints: str = ""):
    from rcl_interfaces.msg import ParameterDescriptor

    return ParameterDescriptor(type=type_, description=description, read_only=read_only,
                               additional_constraints=additional_constraints)


def accept_integers_for_doubles(node, names) -> None:
    """``-p KA1:=400`` and ``param set /plant KA1 400`` send integers; a gain is a double.

    Overrides are converted before the parameters are declared (rclpy keeps them in the
    private ``_parameter_overrides``; it offers no public hook at that point), and later
    sets through a pre-set callback, so every client is served, not only ``gridtune param``.
    """
    from rclpy.parameter import Parameter

    # one callback per node, whatever the number of calls: rclpy concatenates the lists
    # its pre-set callbacks return, so a second one would set every parameter twice (the
    # integer from one list, the double from the other)
    doubles = getattr(node, "_integer_doubles", None)
    first = doubles is None
    if first:
        doubles = node._integer_doubles = set()
    doubles.update(names)

    def as_double(parameter):
        if parameter.name in doubles and parameter.type_ == Parameter.Type.INTEGER:
            return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
        return parameter

    overrides = node._parameter_overrides
    for name in doubles & set(overrides):
        overrides[name] = as_double(overrides[name])
    if first:
        node.add_pre_set_parameters_callback(
            lambda parameters: [as_double(p) for p in parameters])


def declare_model_options(node, case, names) -> dict:
    """Declare ``profile`` (read-only: a named set of readings of the paper's model,
    :mod:`power_sim.profiles`) and the model options ``names``, whose declared defaults are
    that profile's; a ``-p name:=value`` still overrides each. Returns the profile's values."""
    from rcl_interfaces.msg import ParameterType

    from power_sim import profiles

    node.declare_parameter("profile", "literal", descriptor(
        "named readings of the paper's model that set the defaults of the model options "
        "(literal: the equations as written; paper: the readings reproducing its numbers)",
        ParameterType.PARAMETER_STRING, read_only=True,
        additional_constraints="one of: " + ", ".join(profiles.PROFILES)))
    defaults = profiles.resolve(case, node.get_parameter("profile").value)  # names the profile
    accept_integers_for_doubles(node, [name for name in names if name in profiles.OPTIONS
                                       and profiles.OPTIONS[name].bounds is not None])
    for name in names:
        value = defaults[name]
        if isinstance(value, bool):
            desc = descriptor(f"governor of the generator at bus {name[len('governor'):]} in "
                              "service (false: its mechanical power holds Pm0)",
                              ParameterType.PARAMETER_BOOL)
        elif isinstance(value, str):
            option = profiles.OPTIONS[name]
            desc = descriptor(option.description, ParameterType.PARAMETER_STRING,
                              additional_constraints="one of: " + ", ".join(option.choices))
        else:
            option = profiles.OPTIONS[name]
            desc = float_descriptor(option.description, *option.bounds)
        node.declare_parameter(name, value, desc)
    return defaults


def reject_unknown_overrides(node, argv: list[str] | None = None) -> None:
    """Overrides for parameters the node does not have, the way rclpy treats them, but said.

    rclpy ignores them silently, and launch-style parameter files rely on that: a ``/**:``
    section (or a wildcard or namespace one) serves several nodes, each taking its own
    keys. So such a key only gets a warning; a key in a section addressed to this node by
    its exact name is a typo in what was meant for it, and is refused (ValueError: the
    node exits 2 naming it). ``argv``: the process's arguments (default: the ``ros_argv``
    the context was initialised with, else ``sys.argv``)."""
    declared = set(node._parameters)
    unknown = sorted(n for n in node._parameter_overrides
                     if n not in declared and not n.startswith("qos_overrides."))
    if not unknown:
        return
    name = node.get_fully_qualified_name()
    argv = argv if argv is not None else getattr(node.context, "ros_argv", None) or sys.argv
    exact = sorted(set(unknown) & exactly_addressed(argv, name))
    if exact:
        raise ValueError(f"unknown parameter(s) {', '.join(exact)} in the parameter file's "
                         f"section for {name}; it has: " + ", ".join(sorted(declared)))
    node.get_logger().warning(f"ignoring parameter(s) {', '.join(unknown)}: not parameters of "
                              f"{name} (meant for other nodes?)")


def exactly_addressed(argv: list[str], node_name: str) -> set[str]:
    """The parameter names that the ``--params-file`` files of ``argv`` give in a section
    named exactly ``node_name`` (``/worker_0/plant:`` or nested ``/worker_0: plant:``),
    not through a wildcard."""
    import yaml

    names: set[str] = set()

    def visit(key: str, section) -> None:
        if not isinstance(section, dict):
            return
        if "ros__parameters" in section:
            if "*" not in key and "/" + key.strip("/") == node_name:
                names.update(_flatten(section["ros__parameters"]))
            return
        for child, value in section.items():
            visit(f"{key}/{child}", value)

    for path in _params_files(argv):
        try:
            with open(path, encoding="utf-8") as stream:
                document = yaml.safe_load(stream)
        except (OSError, yaml.YAMLError, UnicodeDecodeError):
            continue  # rcl read it already, or refused it
        for key, section in (document or {}).items() if isinstance(document, dict) else ():
            visit(str(key), section)
    return names


def _flatten(parameters, prefix: str = "") -> set[str]:
    if not isinstance(parameters, dict):
        return set()
    out = set()
    for key, value in parameters.items():
        if isinstance(value, dict):
            out |= _flatten(value, f"{prefix}{key}.")
        else:
            out.add(f"{prefix}{key}")
    return out


def _params_files(argv: list[str]) -> list[str]:
    """The ``--params-file FILE`` items inside ``--ros-args ... [--]`` of ``argv``."""
    files, in_ros_args = [], False
    for index, item in enumerate(argv):
        if item == "--ros-args":
            in_ros_args = True
        elif item == "--":
            in_ros_args = False
        elif in_ros_args and item == "--params-file" and index + 1 < len(argv):
            files.append(argv[index + 1])
    return files
