"""Declaration and validation of ROS parameters with units and clear error messages.

Each node describes its parameters as a list of :class:`ParamSpec`. :func:`declare_all`
declares them (with a descriptor whose text carries the unit), validates every value at
start and raises :class:`ParameterError` with one line naming the parameter; the node's
``main`` prints that line and exits with status 2. :func:`install_runtime_validation`
refuses invalid runtime changes with a reason through ``add_on_set_parameters_callback``.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any, Callable, Dict, List, Optional, Sequence

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

Check = Callable[[Any], Optional[str]]


class ParameterError(ValueError):
    """An invalid parameter value; ``str()`` names the parameter, the value and the rule."""


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    Attributes
    ----------
    name : str
        Parameter name.
    default : Any
        Default value; its Python type (bool, int, float, str) is the parameter's type.
        Integers are accepted for float parameters.
    description : str
        Meaning of the parameter, including its unit (SI).
    check : callable, optional
        ``check(value) -> None`` when valid, else a short reason such as ``'must be > 0'``.
    read_only : bool
        True for parameters that only take effect at start (refused at runtime).
    """

    name: str
    default: Any
    description: str
    check: Optional[Check] = None
    read_only: bool = True


def _type_name(value: Any) -> str:
    return {bool: 'bool', int: 'integer', float: 'double', str: 'string'}.get(type(value), type(value).__name__)


def coerce(spec: ParamSpec, value: Any) -> Any:
    """Return ``value`` converted to the spec's type, or raise ``ParameterError``."""
    want = type(spec.default)
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if type(value) is not want:
        raise ParameterError(
            f"parameter '{spec.name}' = {value!r}: expected a {_type_name(spec.default)}, "
            f"got a {_type_name(value)}")
    if want is float and not math.isfinite(value):
        raise ParameterError(f"parameter '{spec.name}' = {value!r}: must be finite")
    return value


def validate(spec: ParamSpec, value: Any) -> Any:
    """Coerce and check one value; return it or raise ``ParameterError``."""
    value = coerce(spec, value)
    if spec.check is not None:
        reason = spec.check(value)
        if reason:
            raise ParameterError(f"parameter '{spec.name}' = {value!r}: {reason}")
    return value


def declare_all(node, specs: Sequence[ParamSpec]) -> Dict[str, Any]:
    """Declare and validate ``specs`` on ``node``; return ``{name: value}``.

    Raises
    ------
    ParameterError
        For the first invalid value, naming the parameter.
    """
    values = {}
    for spec in specs:
        descriptor = ParameterDescriptor(
            description=spec.description, read_only=spec.read_only,
            # Typing is checked here rather than by rclpy, whose type error is a traceback.
            dynamic_typing=True)
        param = node.declare_parameter(spec.name, spec.default, descriptor)
        values[spec.name] = validate(spec, param.value)
    reject_unknown(node, specs)
    return values


#: Parameters every node takes beside its own (rclpy's).
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def known_parameter_names() -> set:
    """Names declared by any smart_beam node (a shared ``/**`` section may give any of them)."""
    from . import controller_node, live, logger_node, plant_node
    names = set(ROS_PARAMETERS)
    for module in (plant_node, controller_node, logger_node, live):
        names.update(s.name for s in module.PARAMS)
    return names


def reject_unknown(node, specs: Sequence[ParamSpec]) -> None:
    """Raise ``ParameterError`` for a given parameter that no smart_beam node declares.

    rclpy ignores overrides of undeclared parameters, so a misspelt name in a parameter
    file would silently leave the default in force.
    """
    # rclpy keeps the overrides (files and -p) of a node only in this private dict.
    given = getattr(node, '_parameter_overrides', {})
    known = known_parameter_names()
    for name in sorted(given):
        if name not in known and not name.startswith('qos_overrides.'):
            raise ParameterError(
                f"parameter '{name}': unknown to every smart_beam node (misspelt?); "
                f"{node.get_name()} takes {sorted(s.name for s in specs)}")


def install_runtime_validation(node, specs: Sequence[ParamSpec],
                               on_change: Callable[[Dict[str, Any]], None]) -> None:
    """Validate runtime parameter changes; apply the accepted ones with ``on_change``.

    Changes to read-only parameters are refused by rclpy itself; invalid values of the
    others are refused here with the same one-line reason as at start.
    """
    by_name = {s.name: s for s in specs}

    def pre_set(params) -> SetParametersResult:
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            try:
                validate(spec, p.value)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def post_set(params) -> None:
        changed = {p.name: validate(by_name[p.name], p.value) for p in params if p.name in by_name}
        if changed:
            on_change(changed)

    node.add_on_set_parameters_callback(pre_set)
    node.add_post_set_parameters_callback(post_set)


# ----------------------------------------------------------------------------- checks

def positive(value) -> Optional[str]:
    """Check ``value > 0``."""
    return None if value > 0 else 'must be > 0'


def non_negative(value) -> Optional[str]:
    """Check ``value >= 0``."""
    return None if value >= 0 else 'must be >= 0'


def in_range(lo: float, hi: float) -> Check:
    """Return a check for ``lo <= value <= hi``."""
    def check(value):
        return None if lo <= value <= hi else f'must be in [{lo}, {hi}]'
    return check


def one_of(*choices: str) -> Check:
    """Return a check that the value is one of ``choices``."""
    def check(value):
        return None if value in choices else f'must be one of {list(choices)}'
    return check


def existing_file_or_empty(value: str) -> Optional[str]:
    """Check that a config path is empty (use the core's default) or names a file."""
    if value == '' or resolve_config_path(value, 'x.yaml').is_file():
        return None
    return 'no such file (give an absolute path, a path relative to the working ' \
           'directory or to the repository config/ directory, or "" for the default)'


def resolve_config_path(value: str, default_name: str) -> pathlib.Path:
    """Resolve a config-file parameter to a path.

    Parameters
    ----------
    value : str
        ``''`` for the core's default file ``config/<default_name>``; an absolute path;
        or a relative path, tried against the working directory and then against the
        repository's ``config/`` directory (where the ROS parameter file points).
    default_name : str
        File name of the core's default, e.g. ``'beam.yaml'``.
    """
    from smart_beam_core.config import default_config_path
    if value == '':
        return pathlib.Path(default_config_path(default_name))
    path = pathlib.Path(value).expanduser()
    if path.is_absolute() or path.exists():
        return path
    return pathlib.Path(default_config_path(default_name)).parent / path


def spec_names(specs: List[ParamSpec]) -> List[str]:
    """Return the names of ``specs`` (for documentation and tests)."""
    return [s.name for s in specs]
